include!("../learn/cuda_link.rs");

fn main() {
    link_torch_cuda_if_asked();
}
