//! dob_mrac
