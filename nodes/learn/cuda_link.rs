// Shared by the build scripts of the binaries that link libtorch (actor, trainer): with their `cuda`
// feature, keep libtorch_cuda linked. The linker would drop it as unused (nothing calls into it by name),
// and then `tch::Cuda::is_available()` is false even on a GPU machine. Use it only with the full PyPI torch
// install: the slim one lacks libtorch_cuda's own dependencies.
fn link_torch_cuda_if_asked() {
    println!("cargo:rerun-if-env-changed=CARGO_FEATURE_CUDA");
    if std::env::var_os("CARGO_FEATURE_CUDA").is_some() {
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed,-ltorch_cuda,--as-needed");
    }
}
