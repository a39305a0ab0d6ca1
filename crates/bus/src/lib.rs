//! The samples the processes exchange and the shared-memory plumbing (iceoryx2) they exchange them over.
//!
//! Not built yet: this crate holds the place of the bus in the workspace so that every part has
//! its home from the start.
