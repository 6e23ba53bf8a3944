//! JUnit XML of flight tests (the format GitLab, GitHub and Jenkins read): one `testsuite`,
//! one `testcase` per test, a `failure` with the failed checks, the figures in `system-out`.

use super::Outcome;

/// XML-escapes text (attributes and content), dropping characters XML 1.0 forbids.
#[must_use]
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(c),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => {}
            c => out.push(c),
        }
    }
    out
}

/// The report.
#[must_use]
pub fn report(suite: &str, outcomes: &[Outcome]) -> String {
    let failures = outcomes.iter().filter(|o| !o.passed()).count();
    let time: f64 = outcomes.iter().map(|o| o.measured.wall_s).sum();
    let mut x = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites tests=\"{}\" failures=\"{failures}\" time=\"{time:.3}\">\n  <testsuite name=\"{}\" tests=\"{}\" failures=\"{failures}\" errors=\"0\" time=\"{time:.3}\">\n",
        outcomes.len(),
        escape(suite),
        outcomes.len()
    );
    for o in outcomes {
        x += &format!(
            "    <testcase name=\"{}\" classname=\"{}\" file=\"{}\" time=\"{:.3}\">\n",
            escape(&o.test.name),
            escape(suite),
            escape(&o.test.source.display().to_string()),
            o.measured.wall_s
        );
        let failed: Vec<_> = o.checks.iter().filter(|c| !c.ok).collect();
        if let Some(first) = failed.first() {
            let body: Vec<String> = failed
                .iter()
                .map(|c| format!("{}: {}", c.what, c.detail))
                .collect();
            x += &format!(
                "      <failure message=\"{}\" type=\"expectation\">{}</failure>\n",
                escape(&format!("{}: {}", first.what, first.detail)),
                escape(&body.join("\n"))
            );
        }
        let figures = serde_json::to_string(&o.measured).unwrap_or_default();
        x += &format!(
            "      <system-out>{}\nrecords: {}</system-out>\n    </testcase>\n",
            escape(&figures),
            escape(&o.records.display().to_string())
        );
    }
    x + "  </testsuite>\n</testsuites>\n"
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Escaped text has no markup characters left and no forbidden control characters.
        #[test]
        fn escaped_text_is_safe(s in ".*") {
            let e = escape(&s);
            prop_assert!(!e.contains('<') && !e.contains('>') && !e.contains('"'));
            prop_assert!(e.chars().all(|c| c as u32 >= 0x20 || "\t\n\r".contains(c)));
            let amp_ok = e.match_indices('&').all(|(i, _)| {
                ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"].iter().any(|x| e[i..].starts_with(x))
            });
            prop_assert!(amp_ok);
        }
    }
}
