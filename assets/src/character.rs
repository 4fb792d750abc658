//! The built-in character: a skeleton of 20+ joints, a skinned mesh and walk/run clips.
