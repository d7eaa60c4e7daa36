//! Transfer-function JSON (native and ParaView), then the TF is evaluated and one segment
//! integrated by `analytic` (what every command does next with a TF).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let src = fits::tf::TfSource::Code;
    if let Ok(tf) = fits::TransferFunction::from_json_str(text, &src, None) {
        let (lo, hi) = tf.domain();
        let _ = tf.color_at(0.5 * (lo + hi));
        if let Ok(m) = fits::Method::build("analytic", &tf, &fits::TableSpec::default()) {
            use fits::SegmentMethod;
            let _ = m.integrate(lo, hi, 1.0);
        }
    }
});
