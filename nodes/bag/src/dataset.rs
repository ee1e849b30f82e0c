//! A bag becomes an offline dataset ([`aeris_dataset`]): its messages, in order, through the same builder
//! that `trainer capture` feeds from live topics.

use crate::reader::{Bag, RawMessage, ReadMode, ReadReport};
use crate::BagError;
pub use aeris_dataset::{Dataset, DatasetBuilder, DatasetReport, Episode};

/// Rebuilds the dataset of a bag. `keep_incomplete` keeps cut episodes (marked `complete: false`).
pub fn load_dataset(bag: &Bag, mode: ReadMode, keep_incomplete: bool) -> Result<Dataset, BagError> {
    Ok(load_dataset_with_report(bag, mode, keep_incomplete)?.0)
}

/// [`load_dataset`], with what reading the bag's files gave (salvaged files, metadata problems).
pub fn load_dataset_with_report(
    bag: &Bag,
    mode: ReadMode,
    keep_incomplete: bool,
) -> Result<(Dataset, ReadReport), BagError> {
    let mut builder = DatasetBuilder::default();
    let read = bag.for_each(mode, |m: RawMessage| builder.push(&m.topic, &m.data))?;
    Ok((builder.finish(keep_incomplete)?, read))
}
