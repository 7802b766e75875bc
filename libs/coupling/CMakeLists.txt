# trackbed::coupling — the ballast-embankment interface (DESIGN.md §5).
trackbed_add_library(coupling DEPS trackbed::granular trackbed::continuum)
