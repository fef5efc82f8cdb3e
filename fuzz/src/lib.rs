//! Fuzz targets of `pfc_rs` as plain functions of bytes, shared by the libFuzzer binaries
//! (`fuzz/fuzz_targets/*.rs`) and the corpus replay test (`rust/tests/fuzz_corpus.rs`,
//! which includes this file), so `cargo test` checks every corpus and crash file without
//! libFuzzer. Each `run` builds a structured input from the bytes ([`Gen`], on
//! `arbitrary::Unstructured`), calls the core, and panics (`assert!`) when a documented
//! property fails: a result that should be finite is not, a bound or certificate is wrong,
//! an error is returned for valid input (or none for invalid input).

use std::sync::Once;

#[path = "gen.rs"]
pub mod gen;
pub use gen::Gen;

#[path = "contact_wrenches.rs"]
pub mod contact_wrenches;
#[path = "epsilon.rs"]
pub mod epsilon;
#[path = "error_model.rs"]
pub mod error_model;
#[path = "exact_cones.rs"]
pub mod exact_cones;
#[path = "hand_model.rs"]
pub mod hand_model;
#[path = "object_mesh.rs"]
pub mod object_mesh;
#[path = "simulate.rs"]
pub mod simulate;

/// libFuzzer's panic hook aborts on every panic, even one the core catches on purpose.
/// The core's deliberate catches are around parry (its convex hull and queries panic on
/// some degenerate geometry: `object::ConvexHull::new`, `pipeline::collision`'s guard, which
/// turns them into `CollisionFailed`): let a panic raised inside parry unwind (to that catch,
/// or, if uncaught, to libFuzzer's own, which aborts; `simulate`'s last-resort catch is
/// flagged by the targets); abort at once on every other panic.
pub fn install_panic_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let file = info.location().map(|l| l.file()).unwrap_or("");
            if file.contains("parry3d") {
                return;
            }
            previous(info);
        }));
    });
}
