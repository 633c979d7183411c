//! External objective (filled in by the external-objective work).
