//! crumple-tests: end-to-end tests (real server, real QUIC, bots) and the lab.
//!
//! Not written yet: they arrive with the server and lab issues.
