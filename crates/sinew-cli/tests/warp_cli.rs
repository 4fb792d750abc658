//! `sinew warp` end to end: the astronaut photo with 8 handles, frames mode, and clear errors.

use sinew_testdata::shared_dir;
use std::path::PathBuf;
use std::process::Command;

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sinew_warp_cli_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

const P: [(u32, u32); 8] = [
    (120, 100),
    (380, 90),
    (250, 200),
    (100, 400),
    (420, 410),
    (256, 330),
    (180, 260),
    (330, 250),
];
const Q: [(u32, u32); 8] = [
    (130, 110),
    (370, 80),
    (262, 190),
    (90, 410),
    (430, 400),
    (250, 345),
    (170, 268),
    (340, 240),
];

fn handle_arg() -> String {
    P.iter()
        .zip(&Q)
        .map(|(p, q)| format!("{},{}>{},{}", p.0, p.1, q.0, q.1))
        .collect::<Vec<_>>()
        .join("; ")
}

fn sinew() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sinew"))
}

#[test]
fn astronaut_pixels_at_targets_equal_source_at_handles() {
    pixels_at_targets_equal_source_at_handles("rigid", "64");
}

#[test]
fn bbw_astronaut_pixels_at_targets_equal_source_at_handles() {
    pixels_at_targets_equal_source_at_handles("bbw", "20");
}

fn pixels_at_targets_equal_source_at_handles(method: &str, grid: &str) {
    let input = shared_dir().join("images/astronaut.png");
    let out = out_dir(&format!("astronaut_{method}")).join("warped.png");
    let status = sinew()
        .arg("warp")
        .arg(&input)
        .args([
            "--handles",
            &handle_arg(),
            "--method",
            method,
            "--grid",
            grid,
            "-o",
        ])
        .arg(&out)
        .status()
        .expect("run sinew");
    assert!(status.success(), "sinew warp --method {method} failed");
    let src = image::open(&input).expect("source").to_rgba8();
    let dst = image::open(&out).expect("output").to_rgba8();
    assert_eq!(src.dimensions(), dst.dimensions());
    for (i, (p, q)) in P.iter().zip(&Q).enumerate() {
        let o = dst.get_pixel(q.0, q.1);
        for c in 0..4 {
            let nb: Vec<i32> = (-1..=1)
                .flat_map(|dy| (-1..=1).map(move |dx| (dx, dy)))
                .map(|(dx, dy)| {
                    src.get_pixel((p.0 as i32 + dx) as u32, (p.1 as i32 + dy) as u32)[c] as i32
                })
                .collect();
            let (lo, hi) = (*nb.iter().min().unwrap(), *nb.iter().max().unwrap());
            let v = o[c] as i32;
            assert!(
                v >= lo - 2 && v <= hi + 2,
                "{method}: handle {i} channel {c}: {v} not in [{lo}, {hi}]"
            );
        }
    }
}

#[test]
fn frames_mode_writes_a_sequence_from_rest_to_targets() {
    let input = shared_dir().join("images/astronaut.png");
    let dir = out_dir("frames");
    let json = dir.join("handles.json");
    let list: Vec<String> = P
        .iter()
        .zip(&Q)
        .map(|(p, q)| {
            format!(
                "{{\"from\": [{}, {}], \"to\": [{}, {}]}}",
                p.0, p.1, q.0, q.1
            )
        })
        .collect();
    std::fs::write(&json, format!("[{}]", list.join(", "))).expect("write json");
    let status = sinew()
        .arg("warp")
        .arg(&input)
        .arg("--handles-file")
        .arg(&json)
        .args([
            "--method",
            "similarity",
            "--grid",
            "32",
            "--frames",
            "3",
            "-o",
        ])
        .arg(dir.join("seq.png"))
        .status()
        .expect("run sinew");
    assert!(status.success());
    let src = image::open(&input).expect("source").to_rgba8();
    let first = image::open(dir.join("seq_000.png"))
        .expect("frame 0")
        .to_rgba8();
    // Frame 0 is the identity (up to bilinear rounding).
    let max = src
        .pixels()
        .zip(first.pixels())
        .flat_map(|(a, b)| (0..4).map(move |c| (a[c] as i32 - b[c] as i32).abs()))
        .max()
        .unwrap_or(0);
    assert!(max <= 1, "frame 0 differs from the source by {max}");
    assert!(dir.join("seq_001.png").is_file() && dir.join("seq_002.png").is_file());
    assert!(!dir.join("seq_003.png").exists());
}

fn stderr_of(args: &[&str]) -> String {
    let out = sinew().arg("warp").args(args).output().expect("run sinew");
    assert!(!out.status.success(), "expected failure for {args:?}");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn clear_errors() {
    let input = shared_dir().join("images/astronaut.png");
    let input = input.to_str().expect("utf-8 path");
    let out = out_dir("errors").join("x.png");
    let out = out.to_str().expect("utf-8 path");
    let e = stderr_of(&[
        "/nonexistent/in.png",
        "--handles",
        "1,1>2,2; 5,5>6,6",
        "-o",
        out,
    ]);
    assert!(e.contains("cannot read image /nonexistent/in.png"), "{e}");
    let e = stderr_of(&[
        input,
        "--handles",
        "10,10>12,12; 50,50>55,52",
        "--method",
        "affine",
        "-o",
        out,
    ]);
    assert!(e.contains("needs at least 3 handles"), "{e}");
    let e = stderr_of(&[input, "--handles", "10,10>12,12; 10,10>55,52", "-o", out]);
    assert!(e.contains("coincide"), "{e}");
    let e = stderr_of(&[input, "--handles", "10,10>12,12; 600,50>55,52", "-o", out]);
    assert!(e.contains("outside the 512x512 image"), "{e}");
    let e = stderr_of(&[input, "--handles", "10,10>12,12; 40,x>55,52", "-o", out]);
    assert!(e.contains("handle 1"), "{e}");
}
