//! The wgpu device: adapter choice, the features the renderer needs, limits, and error
//! scopes that turn every validation, out-of-memory or internal error into a
//! [`GpuError`] instead of wgpu's default panic.

use std::sync::{Arc, Mutex};

use super::GpuError;

/// What to install where no adapter is found (the CI installs exactly these).
pub const INSTALL_HINT: &str = "install a Vulkan driver; for the software one (lavapipe) on Debian/Ubuntu: \
     `apt-get install -y --no-install-recommends mesa-vulkan-drivers libvulkan1`";

/// Features used when the adapter has them: `FLOAT32_BLENDABLE` is required (the f32
/// framebuffer blends), the others are optional (timestamps give GPU pass times; 16-bit
/// unorm textures hold the u16/u12 tables; float filtering for hardware-filtered lookups;
/// the adapter's own format capabilities, where Rgba16Unorm is a blendable render target for
/// the u16/u12 GPU table build, which WebGPU's portable set does not make it).
const WANTED: wgpu::Features = wgpu::Features::FLOAT32_BLENDABLE
    .union(wgpu::Features::FLOAT32_FILTERABLE)
    .union(wgpu::Features::TIMESTAMP_QUERY)
    .union(wgpu::Features::TEXTURE_FORMAT_16BIT_NORM)
    .union(wgpu::Features::TEXTURE_ADAPTER_SPECIFIC_FORMAT_FEATURES);

/// An open device and what it can do.
pub struct Gpu {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// The adapter's description (name, type, driver).
    pub info: wgpu::AdapterInfo,
    /// The features enabled on the device.
    pub features: wgpu::Features,
    /// The device's limits (the adapter's own, so tables may use all it offers).
    pub limits: wgpu::Limits,
    /// Errors that escaped every scope (the uncaptured-error handler stores them here
    /// instead of panicking); checked after each scoped operation.
    uncaptured: Arc<Mutex<Vec<String>>>,
}

impl Gpu {
    /// Opens the first Vulkan adapter (high-performance preference: a discrete GPU before
    /// an integrated one or lavapipe) with [`WANTED`]'s features where present.
    pub fn open() -> Result<Gpu, GpuError> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::VULKAN;
        let instance = wgpu::Instance::new(desc);
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            apply_limit_buckets: false,
        }))
        .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let have = adapter.features();
        if !have.contains(wgpu::Features::FLOAT32_BLENDABLE) {
            return Err(GpuError::MissingFeature {
                adapter: info.name.clone(),
                feature: "FLOAT32_BLENDABLE",
                why: "the f32 framebuffer blends (premultiplied over) into Rgba32Float",
            });
        }
        let features = have & WANTED;
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("ptbench"),
            required_features: features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| GpuError::Device {
            adapter: info.name.clone(),
            reason: e.to_string(),
        })?;
        let uncaptured = Arc::new(Mutex::new(Vec::new()));
        let sink = uncaptured.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut v) = sink.lock() {
                v.push(e.to_string());
            }
        }));
        Ok(Gpu {
            device,
            queue,
            info,
            features,
            limits,
            uncaptured,
        })
    }

    /// True when the adapter is a CPU emulation (lavapipe, SwiftShader): its times are
    /// not GPU figures.
    pub fn is_emulated(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// True when GPU timestamps can be written around passes.
    pub fn has_timestamps(&self) -> bool {
        self.features.contains(wgpu::Features::TIMESTAMP_QUERY)
    }

    /// `name (type, driver)`, for reports.
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {} {})",
            self.info.name, self.info.device_type, self.info.driver, self.info.driver_info
        )
    }

    /// Runs `f` inside validation, out-of-memory and internal error scopes; the first error
    /// any of them caught (or the uncaptured handler saw) becomes `GpuError::Api` with
    /// `what` naming the operation.
    pub fn scoped<T>(
        &self,
        what: &str,
        f: impl FnOnce() -> Result<T, GpuError>,
    ) -> Result<T, GpuError> {
        let internal = self.device.push_error_scope(wgpu::ErrorFilter::Internal);
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = f();
        // Pop in reverse order of pushing (the scopes are a stack).
        let errors = [
            pollster::block_on(validation.pop()),
            pollster::block_on(oom.pop()),
            pollster::block_on(internal.pop()),
        ];
        if let Some(e) = errors.into_iter().flatten().next() {
            return Err(GpuError::Api {
                what: what.to_string(),
                message: e.to_string(),
            });
        }
        if let Some(e) = self.take_uncaptured() {
            return Err(GpuError::Api {
                what: what.to_string(),
                message: e,
            });
        }
        out
    }

    fn take_uncaptured(&self) -> Option<String> {
        let mut v = self.uncaptured.lock().ok()?;
        if v.is_empty() {
            None
        } else {
            let all = v.join("; ");
            v.clear();
            Some(all)
        }
    }

    /// Refuses a 1D/2D/3D texture or a buffer beyond the device's limits, naming the limit.
    pub fn check_texture(
        &self,
        what: &str,
        dim: wgpu::TextureDimension,
        size: [u32; 3],
    ) -> Result<(), GpuError> {
        let l = &self.limits;
        let check = |limit: &'static str, max: u32, got: u32| {
            if got > max {
                Err(GpuError::TooLarge {
                    what: what.to_string(),
                    limit,
                    max: max as u64,
                    got: got as u64,
                })
            } else {
                Ok(())
            }
        };
        match dim {
            wgpu::TextureDimension::D1 => check(
                "max_texture_dimension_1d",
                l.max_texture_dimension_1d,
                size[0],
            ),
            wgpu::TextureDimension::D2 => {
                check(
                    "max_texture_dimension_2d",
                    l.max_texture_dimension_2d,
                    size[0].max(size[1]),
                )?;
                check(
                    "max_texture_array_layers",
                    l.max_texture_array_layers,
                    size[2],
                )
            }
            wgpu::TextureDimension::D3 => check(
                "max_texture_dimension_3d",
                l.max_texture_dimension_3d,
                size[0].max(size[1]).max(size[2]),
            ),
        }
    }

    /// Refuses a buffer of `bytes` beyond `max_buffer_size`.
    pub fn check_buffer(&self, what: &str, bytes: u64) -> Result<(), GpuError> {
        if bytes > self.limits.max_buffer_size {
            return Err(GpuError::TooLarge {
                what: what.to_string(),
                limit: "max_buffer_size",
                max: self.limits.max_buffer_size,
                got: bytes,
            });
        }
        Ok(())
    }
}
