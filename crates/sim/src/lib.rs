//! Multimachine dynamics, exciters, integrators, controllers and scenarios.
