#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    pfc_fuzz::install_panic_hook();
    pfc_fuzz::exact_cones::run(data);
});
