//! The committed `include/sinew.h` is what cbindgen generates from this crate today; set
//! `SINEW_BLESS_HEADER=1` to rewrite it.

use std::path::Path;

#[test]
fn committed_header_matches_a_fresh_generation() {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config =
        cbindgen::Config::from_file(crate_dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut fresh = Vec::new();
    cbindgen::Builder::new()
        .with_crate(crate_dir)
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header")
        .write(&mut fresh);
    let fresh = String::from_utf8(fresh).expect("UTF-8 header");
    let path = crate_dir.join("include/sinew.h");
    if std::env::var_os("SINEW_BLESS_HEADER").is_some() {
        std::fs::write(&path, &fresh).expect("write include/sinew.h");
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == fresh,
        "include/sinew.h is stale: run `SINEW_BLESS_HEADER=1 cargo test -p sinew-capi --test header` \
         and commit it"
    );
    // The conventions the header must keep.
    for needle in [
        "SINEW_ABI_VERSION 1",
        "SINEW_SKIN_LBS = 0",
        "SINEW_SKIN_DQS = 1",
        "typedef uint32_t SinewStatus;",
        "SINEW_E_BUFFER_TOO_SMALL = 4",
        "SinewStatus sinew_last_error(char *buf, size_t len, size_t *written);",
    ] {
        assert!(fresh.contains(needle), "header lacks `{needle}`");
    }
}
