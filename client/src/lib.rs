//! crumple-client (filled by a later issue)
