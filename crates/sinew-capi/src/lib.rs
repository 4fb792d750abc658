//! Sinew C ABI for other engines.
