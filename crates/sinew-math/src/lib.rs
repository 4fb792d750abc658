//! Sinew math: quaternion log/exp/pow/blend, dual quaternions, polar decomposition (on glam f32).
