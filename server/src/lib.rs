//! crumple-server: the authoritative QUIC server around `crumple-shared`.
//!
//! Not written yet: it arrives with the server issue. Until then the main job
//! is the crash demo of `crumple-shared` (see README.md).
