//! A transparent background from C: alpha 0 outside the head, 255 on it, in frames and dumps.

use super::*;

/// `alpha_test.c` plain and under AddressSanitizer + UBSan.
#[test]
fn a_transparent_background_from_c_gives_alpha_0_outside_the_head_and_255_on_it() {
    for mode in [Mode::Plain, Mode::Sanitizers] {
        let dir = tmp(&format!("alpha-{}", mode.name()));
        let exe = build(
            &[root().join("ffi/tests/c/alpha_test.c")],
            &dir,
            "alpha_test",
            mode,
        );
        let out = exec(&exe, &[dir.as_os_str()], mode);
        assert!(out.contains("all checks passed"), "{out}");
    }
}
