//! Procedural arms: the twist arm and the bent arm (two bones along x).
