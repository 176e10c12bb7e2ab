//! hsmc
