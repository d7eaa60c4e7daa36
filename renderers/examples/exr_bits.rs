//! Compares two EXR images bit for bit, colour and coverage (`cargo run --release -p renderers --example exr_bits -- A.exr B.exr`; exit 1 if any bit differs). `ptbench compare` prints the same count in its "bits" line but always exits 0, and `cmp` of the files is no test: the exr crate writes chunks in the order they finish.
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let x = renderers::image::Image::read_exr(std::path::Path::new(&a[1])).unwrap();
    let y = renderers::image::Image::read_exr(std::path::Path::new(&a[2])).unwrap();
    assert_eq!((x.width, x.height), (y.width, y.height), "size");
    let mut diff = 0usize;
    let mut first = None;
    for (k, (p, q)) in x.data.iter().zip(&y.data).enumerate() {
        if p.map(f32::to_bits) != q.map(f32::to_bits) {
            diff += 1;
            first.get_or_insert((k, *p, *q));
        }
    }
    let cx = x.coverage.clone().unwrap_or_default();
    let cy = y.coverage.clone().unwrap_or_default();
    let cdiff = cx
        .iter()
        .zip(&cy)
        .filter(|(a, b)| a.to_bits() != b.to_bits())
        .count()
        + cx.len().abs_diff(cy.len());
    let nz = x.data.iter().filter(|p| p[3] != 0.0).count();
    println!(
        "{} vs {}: {}x{}, {} pixels differ in bits, {} coverage differ, {} non-zero alpha; first {:?}",
        a[1], a[2], x.width, x.height, diff, cdiff, nz, first
    );
    if diff > 0 || cdiff > 0 {
        std::process::exit(1);
    }
}
