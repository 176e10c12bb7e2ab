//! lqr
