//! crumple-tests (filled by a later issue)
