//! Sinew weights: bone heat, bounded biharmonic weights, harmonic and mean value coordinates.
