//! mass_spring
