//! Assembling a binary glTF: one buffer, one view per accessor, JSON from `gltf::json` types.

use gltf::json::{self, validation::Checked::Valid, validation::USize64};

/// A glTF document under construction and its binary chunk.
#[derive(Debug, Default)]
pub struct GlbBuilder {
    pub root: json::Root,
    bin: Vec<u8>,
}

/// Component types the writer uses.
#[derive(Clone, Copy, Debug)]
pub enum Component {
    F32,
    U16,
    U32,
}

impl GlbBuilder {
    pub fn new(generator: &str) -> Self {
        let mut root = json::Root {
            asset: json::Asset {
                generator: Some(generator.to_owned()),
                ..Default::default()
            },
            ..Default::default()
        };
        root.buffers.push(json::Buffer {
            byte_length: USize64(0),
            name: None,
            uri: None,
            extensions: None,
            extras: Default::default(),
        });
        Self {
            root,
            bin: Vec::new(),
        }
    }

    /// Appends `bytes` as a buffer view and returns an accessor over it. `min`/`max` are written
    /// where glTF requires them (positions, animation inputs).
    #[allow(clippy::too_many_arguments)]
    pub fn accessor(
        &mut self,
        bytes: &[u8],
        count: usize,
        component: Component,
        type_: json::accessor::Type,
        target: Option<json::buffer::Target>,
        bounds: Option<(Vec<f32>, Vec<f32>)>,
    ) -> json::Index<json::Accessor> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        let view = self.root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: target.map(Valid),
            extensions: None,
            extras: Default::default(),
        });
        let component_type = match component {
            Component::F32 => json::accessor::ComponentType::F32,
            Component::U16 => json::accessor::ComponentType::U16,
            Component::U32 => json::accessor::ComponentType::U32,
        };
        let (min, max) = match bounds {
            Some((lo, hi)) => (Some(json::Value::from(lo)), Some(json::Value::from(hi))),
            None => (None, None),
        };
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Valid(json::accessor::GenericComponentType(component_type)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(type_),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    /// f32 data in groups of `width` (3 for VEC3, 16 for MAT4...).
    pub fn floats(
        &mut self,
        data: &[f32],
        type_: json::accessor::Type,
        width: usize,
        target: Option<json::buffer::Target>,
        with_bounds: bool,
    ) -> json::Index<json::Accessor> {
        let count = data.len() / width.max(1);
        let bounds = with_bounds.then(|| {
            let mut lo = vec![f32::INFINITY; width];
            let mut hi = vec![f32::NEG_INFINITY; width];
            for chunk in data.chunks_exact(width) {
                for k in 0..width {
                    lo[k] = lo[k].min(chunk[k]);
                    hi[k] = hi[k].max(chunk[k]);
                }
            }
            (lo, hi)
        });
        self.accessor(
            bytemuck::cast_slice(data),
            count,
            Component::F32,
            type_,
            target,
            bounds,
        )
    }

    /// The GLB bytes. The JSON is padded with spaces and the binary chunk with zeros to four
    /// bytes, as the GLB specification asks.
    pub fn finish(mut self) -> Result<Vec<u8>, crate::RenderError> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        self.root.buffers[0].byte_length = USize64::from(self.bin.len());
        let mut json_bytes = json::serialize::to_vec(&self.root)
            .map_err(|e| crate::RenderError::Gltf(e.to_string()))?;
        while !json_bytes.len().is_multiple_of(4) {
            json_bytes.push(b' ');
        }
        let length = 12 + 8 + json_bytes.len() + 8 + self.bin.len();
        let glb = gltf::binary::Glb {
            header: gltf::binary::Header {
                magic: *b"glTF",
                version: 2,
                length: length as u32,
            },
            json: std::borrow::Cow::Owned(json_bytes),
            bin: Some(std::borrow::Cow::Owned(self.bin)),
        };
        let mut out = Vec::with_capacity(length);
        glb.to_writer(&mut out)
            .map_err(|e| crate::RenderError::Gltf(e.to_string()))?;
        Ok(out)
    }
}
