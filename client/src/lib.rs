//! crumple-client: the thin client library and bot CLI.
//!
//! Not written yet: it arrives with the server issue.
