//! fuzzy_pid
