//! Shared bench setup (see benches/).
