//! Compares two EXR images bit for bit, colour and coverage (`cargo run --release -p renderers --example exr_bits -- A.exr B.exr`; exit 1 if any bit differs). `ptbench compare` prints the same counts (`image::BitDiff`) in its "bits" line but always exits 0, and `cmp` of the files is no test: the exr crate writes chunks in the order they finish.
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let x = renderers::image::Image::read_exr(std::path::Path::new(&a[1])).unwrap();
    let y = renderers::image::Image::read_exr(std::path::Path::new(&a[2])).unwrap();
    assert_eq!((x.width, x.height), (y.width, y.height), "size");
    let d = renderers::image::BitDiff::of(&x, &y);
    let first = x
        .data
        .iter()
        .zip(&y.data)
        .position(|(p, q)| p.map(f32::to_bits) != q.map(f32::to_bits))
        .map(|k| (k, x.data[k], y.data[k]));
    let nz = x.data.iter().filter(|p| p[3] != 0.0).count();
    println!(
        "{} vs {}: {}x{}, {} pixels differ in bits, {} coverage differ, {} non-zero alpha; first {:?}",
        a[1], a[2], x.width, x.height, d.pixels, d.coverage, nz, first
    );
    if d != renderers::image::BitDiff::default() {
        std::process::exit(1);
    }
}
