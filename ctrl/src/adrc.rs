//! adrc
