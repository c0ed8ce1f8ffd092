//! crumple-server (filled by a later issue)
