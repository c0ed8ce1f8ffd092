//! crush
