//! Tool controllers (being written).
