//! What a render uploads from the CPU to the device, and the device resources kept between
//! renders so that only what changed is uploaded again (issue 11: "a TF change re-uploads
//! only what changed").
//!
//! Every uploaded resource sits in a slot with the hash of the bytes it was made from
//! ([`content_hash`]); a render that would upload the same bytes into the same slot reuses
//! the resource instead, and [`Uploads`] counts what was actually written. So after a TF
//! change the TF-independent resources (the `partial` Ψ table, the `poly*` `1 − exp`
//! table, the mesh's points, tetrahedra and the order) stay on the device, and so do the
//! fans the CPU wrote if the TF's culling leaves them unchanged.

/// A 64-bit hash of `bytes` (and their length): word-wise multiply–xor–rotate with a
/// final avalanche. Not cryptographic; enough to tell one upload's contents from
/// another's, and fast (a few GB/s) so that hashing is far cheaper than uploading.
pub fn content_hash(bytes: &[u8]) -> u64 {
    const K: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut h = (bytes.len() as u64).wrapping_mul(K) ^ 0x243F_6A88_85A3_08D3;
    let mut words = bytes.chunks_exact(8);
    for w in &mut words {
        let v = u64::from_le_bytes(w.try_into().expect("8 bytes"));
        h = (h ^ v).wrapping_mul(K).rotate_left(29);
    }
    let mut tail = [0u8; 8];
    let rest = words.remainder();
    tail[..rest.len()].copy_from_slice(rest);
    h = (h ^ u64::from_le_bytes(tail)).wrapping_mul(K);
    h ^= h >> 32;
    h = h.wrapping_mul(K);
    h ^ (h >> 29)
}

/// What one render uploaded to the device.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Uploads {
    /// Bytes written from the CPU to the device, all resources together.
    pub bytes: u64,
    /// Each upload: the resource's label and its bytes, in order.
    pub items: Vec<(&'static str, u64)>,
}

impl Uploads {
    /// Records an upload of `bytes` to `what`.
    pub fn add(&mut self, what: &'static str, bytes: u64) {
        self.bytes += bytes;
        self.items.push((what, bytes));
    }

    /// True when `what` was uploaded.
    pub fn uploaded(&self, what: &str) -> bool {
        self.items.iter().any(|(w, _)| *w == what)
    }
}

/// A device buffer in a slot, with the hash of its contents.
pub type BufferSlot = Option<(u64, wgpu::Buffer)>;

/// The buffer of `slot` if it holds `contents`, else a new buffer initialised with them
/// (recorded in `up` under `label`) stored into the slot.
pub fn cached_buffer(
    device: &wgpu::Device,
    slot: &mut BufferSlot,
    label: &'static str,
    contents: &[u8],
    usage: wgpu::BufferUsages,
    up: &mut Uploads,
) -> wgpu::Buffer {
    use wgpu::util::DeviceExt;
    let h = content_hash(contents);
    if let Some((k, b)) = slot
        && *k == h
        && b.size() == contents.len() as u64
        && b.usage() == usage
    {
        return b.clone();
    }
    let b = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents,
        usage,
    });
    up.add(label, contents.len() as u64);
    *slot = Some((h, b.clone()));
    b
}
