//! The layout's rules, checked on the sources (DESIGN.md, issue 8): the plant is pure physics,
//! the vehicle core and the controllers import neither the plant nor tokio nor mavlink, only
//! the edges that must import the plant do, the vehicle's state is private, message ids are
//! the generated constants, and no file or function grows past what a reader can hold.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out.sort();
    out
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Lines that use `krate` as a path (imports and fully qualified uses), comments aside.
fn uses(text: &str, krate: &str) -> Vec<String> {
    let pats = [format!("{krate}::"), format!("use {krate};")];
    text.lines()
        .map(str::trim)
        .filter(|l| !l.starts_with("//"))
        .filter(|l| pats.iter().any(|p| l.contains(p.as_str())))
        .filter(|l| {
            // `crate::x::sitl` or `mission::...` are not the crate `sitl`.
            l.split(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
                .any(|w| w.starts_with(&format!("{krate}::")) || w == krate)
        })
        .map(String::from)
        .collect()
}

#[test]
fn the_plant_crate_is_pure_physics() {
    let toml = read(&root().join("sitl/Cargo.toml"));
    let deps = toml
        .split("[dependencies]")
        .nth(1)
        .and_then(|d| d.split("\n[").next())
        .unwrap_or("");
    let names: Vec<&str> = deps
        .lines()
        .filter_map(|l| l.split(['.', '=', ' ']).next())
        .filter(|n| !n.is_empty())
        .collect();
    for n in &names {
        assert!(
            ["nalgebra", "serde", "toml", "thiserror"].contains(n),
            "sitl depends on {n}: the plant is physics only"
        );
    }
    for f in rust_files(&root().join("sitl/src")) {
        let text = read(&f);
        for k in ["tokio", "mavlink", "std::net"] {
            assert!(uses(&text, k).is_empty(), "{} uses {k}", f.display());
        }
    }
}

#[test]
fn the_core_imports_neither_the_plant_nor_tokio_nor_mavlink() {
    for dir in ["src/vehicle", "src/control"] {
        for f in rust_files(&root().join(dir)) {
            let text = read(&f);
            for k in ["sitl", "tokio", "mavlink"] {
                let u = uses(&text, k);
                assert!(u.is_empty(), "{} uses {k}: {u:?}", f.display());
            }
        }
    }
}

#[test]
fn only_the_edges_that_drive_the_plant_import_it() {
    let allowed = [
        "src/main.rs",
        "src/run_cmd.rs",
        "src/run.rs",
        "src/plant_link.rs",
        // PX4's simulator endpoint (`plant --px4`), the plant's other edge.
        "src/plant_link/",
        "src/sim/",
        // `bench` times one plant step (the in-process limit its figures are measured against).
        "src/bench_cmd.rs",
    ];
    for f in rust_files(&root().join("src")) {
        let rel = f.strip_prefix(root()).expect("under the root");
        let rel = rel.to_string_lossy().replace('\\', "/");
        if allowed.iter().any(|a| rel.starts_with(a)) {
            continue;
        }
        let u = uses(&read(&f), "sitl");
        assert!(u.is_empty(), "{rel} imports the plant crate: {u:?}");
    }
}

/// The body of `struct NAME { ... }` in `text`.
fn struct_body<'a>(text: &'a str, name: &str) -> &'a str {
    let start = text
        .find(&format!(" struct {name} {{"))
        .unwrap_or_else(|| panic!("no struct {name}"));
    let body = &text[start..];
    &body[..body.find("\n}").expect("struct end")]
}

/// The vehicle's subsystems whose state is their own (no public field): the vehicle, and each
/// subsystem it is composed of.
const SUBSYSTEMS: [(&str, &str); 15] = [
    ("src/vehicle/mod.rs", "Vehicle"),
    ("src/vehicle/config.rs", "Config"),
    ("src/vehicle/sensing/mod.rs", "Sensing"),
    ("src/vehicle/sensing/estimation.rs", "Estimation"),
    ("src/vehicle/commander/mod.rs", "Commander"),
    ("src/vehicle/commander/arbiter/mod.rs", "Arbiter"),
    ("src/vehicle/commander/failsafe.rs", "Failsafes"),
    ("src/vehicle/navigator/mod.rs", "Navigator"),
    ("src/vehicle/navigator/offboard.rs", "Offboard"),
    ("src/vehicle/navigator/manual.rs", "Manual"),
    ("src/vehicle/geofence.rs", "Geofence"),
    ("src/vehicle/payload.rs", "Payloads"),
    ("src/vehicle/vtol/forward.rs", "Forward"),
    ("src/vehicle/flight.rs", "Flight"),
    ("src/vehicle/failure.rs", "Failures"),
];

/// The vehicle is the wiring of its subsystems: a dozen or so fields, and only the front
/// door's files (mod.rs: construction, snapshot, notices; step.rs: the step; apply.rs: the
/// commands) write `impl Vehicle`. Everything else is a subsystem's own method.
#[test]
fn the_vehicle_is_a_composition_of_a_dozen_subsystems() {
    let text = read(&root().join("src/vehicle/mod.rs"));
    let body = struct_body(&text, "Vehicle");
    let fields: Vec<&str> = body
        .lines()
        .skip(1)
        .map(str::trim)
        .filter(|l| !l.starts_with("//") && l.contains(':'))
        .collect();
    assert!(
        fields.len() <= 13,
        "Vehicle has {} fields: {fields:?}",
        fields.len()
    );
    let mut impls: Vec<String> = rust_files(&root().join("src/vehicle"))
        .into_iter()
        .filter(|f| read(f).lines().any(|l| l.trim_end() == "impl Vehicle {"))
        .map(|f| f.strip_prefix(root()).unwrap_or(&f).display().to_string())
        .collect();
    impls.sort();
    assert_eq!(
        impls,
        [
            "src/vehicle/apply.rs",
            "src/vehicle/mod.rs",
            "src/vehicle/step.rs"
        ],
        "files that write impl Vehicle"
    );
}

#[test]
fn the_vehicle_and_its_subsystems_have_no_public_fields() {
    for (file, name) in SUBSYSTEMS {
        let text = read(&root().join(file));
        let body = struct_body(&text, name);
        assert!(
            !body
                .lines()
                .skip(1)
                .any(|l| l.trim_start().starts_with("pub")),
            "{name} has a public field:\n{body}"
        );
    }
}

#[test]
fn message_ids_are_the_generated_constants() {
    // `match id { 0 => ..., 33 => ... }` and `message_id() == 76` are what this forbids.
    for f in rust_files(&root().join("src/link")) {
        for (i, l) in read(&f).lines().enumerate() {
            let t = l.trim();
            let bare = |pat: &str| {
                t.split(pat)
                    .skip(1)
                    .any(|rest| rest.trim_start().starts_with(|c: char| c.is_ascii_digit()))
            };
            assert!(
                !(bare("hz(") || bare("message_id() ==") || bare("msg_id ==") || bare("id ==")),
                "{}:{}: a bare message id: {t}",
                f.display(),
                i + 1
            );
        }
    }
}

/// Files over the limit as (file, lines), functions as (file, function, lines).
type Oversized = (Vec<(String, usize)>, Vec<(String, String, usize)>);

/// What is over the limits.
fn sizes(limit_file: usize, limit_fn: usize) -> Oversized {
    let mut files = Vec::new();
    let mut fns = Vec::new();
    for dir in ["src", "sitl/src", "mission/src"] {
        for f in rust_files(&root().join(dir)) {
            let rel = f.strip_prefix(root()).expect("root").display().to_string();
            let text = read(&f);
            let lines: Vec<&str> = text.lines().collect();
            // Test modules in their own files (tests.rs, or a tests/ folder of them) hold tables
            // of cases: not counted.
            let in_tests = f
                .parent()
                .and_then(|d| d.file_name())
                .is_some_and(|d| d == "tests");
            if in_tests || f.file_name().is_some_and(|n| n == "tests.rs") {
                continue;
            }
            let code_end = lines
                .iter()
                .position(|l| l.trim() == "#[cfg(test)]")
                .unwrap_or(lines.len());
            if code_end > limit_file {
                files.push((rel.clone(), code_end));
            }
            let mut i = 0;
            while i < code_end {
                let l = lines[i];
                let indent = l.len() - l.trim_start().len();
                let t = l.trim_start();
                let is_fn = [
                    "fn ",
                    "pub fn ",
                    "pub(crate) fn ",
                    "pub(super) fn ",
                    "async fn ",
                    "pub async fn ",
                ]
                .iter()
                .any(|p| t.starts_with(p));
                if is_fn && !t.ends_with(';') {
                    let close = " ".repeat(indent) + "}";
                    let end = (i..code_end).find(|&j| lines[j] == close).unwrap_or(i);
                    let name = t
                        .split("fn ")
                        .nth(1)
                        .unwrap_or("")
                        .split(['(', '<'])
                        .next()
                        .unwrap_or("");
                    if end - i + 1 > limit_fn {
                        fns.push((rel.clone(), name.to_string(), end - i + 1));
                    }
                }
                i += 1;
            }
        }
    }
    (files, fns)
}

#[test]
fn no_file_or_function_outgrows_a_reader() {
    // DESIGN: no file over ~500 lines of code, no function over ~80 (tests aside).
    let (files, fns) = sizes(550, 90);
    assert!(
        files.is_empty() && fns.is_empty(),
        "files over 550 lines: {files:?}\nfunctions over 90 lines: {fns:?}"
    );
}

/// The top-level module (`src/X.rs` or `src/X/`) each `crate::X` path in `text` names, the
/// test modules and comments aside.
fn crate_modules(text: &str) -> Vec<String> {
    let code = text.split("#[cfg(test)]").next().unwrap_or("");
    let mut out = Vec::new();
    for l in code.lines().map(|l| l.split("//").next().unwrap_or("")) {
        for (i, _) in l.match_indices("crate::") {
            let before = l[..i].chars().last();
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                continue; // `vtol_sitl_crate::` and the like
            }
            let name: String = l[i + 7..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            out.push(name);
        }
    }
    out
}

type Edges = std::collections::BTreeMap<String, std::collections::BTreeSet<String>>;

/// A circle in the import graph, if there is one (depth-first: a module met again on the
/// path closes it).
fn find_circle(edges: &Edges) -> Option<Vec<String>> {
    fn visit(
        m: &str,
        edges: &Edges,
        path: &mut Vec<String>,
        done: &mut std::collections::BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == m) {
            let mut circle = path[i..].to_vec();
            circle.push(m.to_string());
            return Some(circle);
        }
        if done.contains(m) {
            return None;
        }
        path.push(m.to_string());
        for t in edges.get(m).into_iter().flatten() {
            if let Some(c) = visit(t, edges, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(m.to_string());
        None
    }
    let mut done = Default::default();
    edges
        .keys()
        .find_map(|m| visit(m, edges, &mut Vec::new(), &mut done))
}

#[test]
fn no_import_circle_between_the_libs_modules() {
    let src = root().join("src");
    let mut modules: Vec<String> = Vec::new();
    for e in std::fs::read_dir(&src).expect("src").flatten() {
        let p = e.path();
        let stem = p
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("")
            .to_string();
        let module = p.is_dir()
            || (p.extension().is_some_and(|x| x == "rs") && stem != "lib" && stem != "main");
        if module && !modules.contains(&stem) {
            modules.push(stem);
        }
    }
    modules.sort();
    let files_of = |m: &str| {
        let mut f = rust_files(&src.join(m));
        let single = src.join(format!("{m}.rs"));
        if single.exists() {
            f.push(single);
        }
        f
    };
    let mut edges = Edges::default();
    for m in &modules {
        for f in files_of(m) {
            for t in crate_modules(&read(&f)) {
                if &t != m && modules.contains(&t) {
                    edges.entry(m.clone()).or_default().insert(t);
                }
            }
        }
    }
    if let Some(c) = find_circle(&edges) {
        panic!("import circle in src/: {}", c.join(" -> "));
    }
    // The check sees the edges it must: the vehicle uses the controllers and the parameters.
    assert!(edges["vehicle"].contains("control") && edges["control"].contains("params"));
}

#[test]
fn the_circle_check_finds_a_circle() {
    assert_eq!(
        crate_modules(
            "use crate::vehicle::params::Params;\nlet x = crate::control::f(); // crate::sim"
        ),
        vec!["vehicle", "control"]
    );
    assert!(crate_modules("#[cfg(test)]\nuse crate::sim;").is_empty());
    let graph = |pairs: &[(&str, &str)]| {
        let mut e = Edges::default();
        for (a, b) in pairs {
            e.entry(a.to_string()).or_default().insert(b.to_string());
        }
        e
    };
    assert_eq!(
        find_circle(&graph(&[("a", "b"), ("b", "c"), ("a", "c")])),
        None
    );
    assert_eq!(
        find_circle(&graph(&[("a", "b"), ("b", "c"), ("c", "a")])),
        Some(vec!["a".into(), "b".into(), "c".into(), "a".into()])
    );
}
