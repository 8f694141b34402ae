//! Phonemes: the IPA inventory with articulatory features, converters from other alphabets,
//! label-file readers and the segment timeline they produce.
//!
//! Everything downstream (coarticulation, streaming) works on IPA [`Timeline`]s; times are
//! seconds.

pub mod azure;
pub mod inventory;
pub mod json;
pub(crate) mod lab;
pub mod oculus;
mod pho;
pub mod polly;
mod raw;
pub mod read;
pub mod symbols;
pub mod textgrid;
pub mod timeline;
pub mod words;

pub use inventory::{lookup, split_ipa, Features, Manner, Phone, Place, PAUSE};
pub use read::{
    read_bytes, read_file, read_labels, read_labels_bytes, Format, Labels, ReadOptions,
};
pub use symbols::SymbolSet;
pub use timeline::{Rejected, Segment, Timeline};
