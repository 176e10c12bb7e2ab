//! mrac
