//! Lets the binaries and test executables find the MuJoCo library that launch_scripts/setup.sh
//! unpacked into .deps (no LD_LIBRARY_PATH needed), and rebuilds when the task models change.
fn main() {
    let root = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let lib_dir = format!("{root}/.deps/mujoco/lib");
    println!("cargo::rustc-link-arg=-Wl,-rpath,{lib_dir}");
    println!("cargo::rerun-if-changed=.deps/.stamp");
    println!("cargo::rerun-if-changed=build.rs");
}
