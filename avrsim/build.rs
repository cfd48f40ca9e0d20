//! With the `simavr` feature: compile the C shim against simavr's headers and
//! link libsimavr and libelf. `pkg-config simavr` fails on Debian 12 (its .pc
//! needs a libelf.pc that is not shipped), so the paths are fixed here; set
//! AVRSIM_SIMAVR_INCLUDE (the folder holding `simavr/`) and
//! AVRSIM_SIMAVR_LIBDIR to override them.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=csrc/shim.c");
    println!("cargo:rerun-if-env-changed=AVRSIM_SIMAVR_INCLUDE");
    println!("cargo:rerun-if-env-changed=AVRSIM_SIMAVR_LIBDIR");
    #[cfg(feature = "simavr")]
    build_shim();
}

#[cfg(feature = "simavr")]
fn build_shim() {
    let include = std::env::var("AVRSIM_SIMAVR_INCLUDE").unwrap_or_else(|_| "/usr/include".into());
    let header = std::path::Path::new(&include).join("simavr/sim_avr.h");
    if !header.exists() {
        panic!(
            "avrsim: feature `simavr` needs simavr's headers, but {} does not exist \
             (Debian/Ubuntu: apt-get install libsimavr-dev; or set AVRSIM_SIMAVR_INCLUDE)",
            header.display()
        );
    }
    cc::Build::new()
        .file("csrc/shim.c")
        .include(&include)
        // simavr's own headers include each other as "sim_avr.h"
        .include(std::path::Path::new(&include).join("simavr"))
        .flag_if_supported("-std=gnu99")
        .flag_if_supported("-Wno-unused-parameter")
        .warnings(true)
        .compile("avrsim_shim");
    if let Ok(dir) = std::env::var("AVRSIM_SIMAVR_LIBDIR") {
        println!("cargo:rustc-link-search=native={dir}");
    }
    println!("cargo:rustc-link-lib=simavr");
    println!("cargo:rustc-link-lib=elf");
}
