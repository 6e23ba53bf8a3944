"""vtol-sitl's Python side beside the pytest plugin: the Ray driver of Monte Carlo studies
(``python -m vtol_sitl.montecarlo``)."""
