//! Key-group storage of a built clip: T/R/S tracks split into runs sampled together, each
//! group of tracks sharing one key array stored interleaved (key-major).

use super::{Clip, Interpolation, Run};
use crate::error::Channel;

impl Clip {
    /// Finds the runs of T, R and S tracks (see [`Run`]) and stores each group of two or more
    /// tracks interleaved. Build appends every track's values in track order, so a group's
    /// values are one contiguous region, transposed here from track-major to key-major.
    pub(super) fn interleave_groups(&mut self) {
        let mut runs = Vec::new();
        let mut start = 0usize;
        let end = self.ends[2];
        while start < end {
            let first = self.tracks[start];
            let groupable = first.interpolation != Interpolation::CubicSpline;
            let mut stop = start + 1;
            while groupable
                && stop < end
                && self.tracks[stop].channel == first.channel
                && self.tracks[stop].interpolation == first.interpolation
                && self.tracks[stop].key_offset == first.key_offset
                && self.tracks[stop].key_count == first.key_count
            {
                stop += 1;
            }
            let len = stop - start;
            let dense =
                (start..stop).all(|i| self.tracks[i].target == first.target + (i - start) as u32);
            if len > 1 {
                let (base, n) = (first.value_offset as usize, first.key_count as usize);
                match first.channel {
                    Channel::Rotation => transpose(&mut self.quats[base..base + len * n], len, n),
                    _ => transpose(&mut self.vec3s[base..base + len * n], len, n),
                }
                for (g, tr) in self.tracks[start..stop].iter_mut().enumerate() {
                    tr.value_offset = (base + g) as u32;
                    tr.value_stride = len as u32;
                }
            }
            runs.push(Run {
                start: start as u32,
                len: len as u32,
                dense,
            });
            start = stop;
        }
        // Runs never cross a channel boundary, so each channel's runs end where its tracks do.
        let end_of = |tracks: usize| runs.partition_point(|r: &Run| (r.start as usize) < tracks);
        self.run_ends = [end_of(self.ends[0]), end_of(self.ends[1])];
        self.runs = runs;
    }
}

/// Rewrites `rows × cols` values stored row by row as `cols × rows` (row `r`, column `c` moves
/// to `c · rows + r`).
fn transpose<T: Copy>(values: &mut [T], rows: usize, cols: usize) {
    let src = values.to_vec();
    for r in 0..rows {
        for c in 0..cols {
            values[c * rows + r] = src[r * cols + c];
        }
    }
}
