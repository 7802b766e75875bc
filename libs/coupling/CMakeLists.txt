# trackbed::coupling — the ballast-embankment interface (DESIGN.md §5).
# Sources: src/*.cpp (globbed). FeSurfaceBoundary lies in fe_surface_boundary.cpp (faces
# and their motion), fe_surface_contacts.cpp (contact search), fe_surface_forces.cpp
# (contact forces and the hand-off) and fe_surface_state.cpp (checkpoint state).
trackbed_add_library(coupling DEPS trackbed::core trackbed::granular trackbed::continuum)
