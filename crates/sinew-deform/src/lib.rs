//! Sinew CPU deformers over vertex streams: skinning (LBS, DQS), morph, lattice, image warp, cage.
