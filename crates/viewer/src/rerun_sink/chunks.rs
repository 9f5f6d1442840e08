//! How data reaches the SDK's stream: static content and columns of rows built into
//! chunks directly (one chunk per entity and block, sequential row ids, no per-sample
//! logging and nothing held back in the SDK's batcher), collected per call and handed
//! on at its end; the static style of an entity logged once.

use rerun::SerializedComponentColumn;
use rerun::log::{Chunk, ChunkId, RowId};
use rerun::{AsComponents, Scalars, SeriesLines, TimeColumn, TimePoint};

use super::RerunSink;
use crate::ViewerError;

impl RerunSink {
    /// Log `lines` as the static style of `path`, once per entity.
    pub(super) fn style_once(
        &mut self,
        path: &str,
        lines: impl FnOnce() -> SeriesLines,
    ) -> Result<(), ViewerError> {
        if self.styled.contains(path) {
            return Ok(());
        }
        self.send_static(path, &lines())?;
        self.styled.insert(path.to_string());
        Ok(())
    }

    /// Send `data` as the static (timeless) content of `path`, as one chunk handed to the
    /// sink at once (`log_static` would hold the row in the SDK's batcher until the next
    /// flush, so nothing of it could be encoded while the caller goes on).
    pub(super) fn send_static(
        &mut self,
        path: &str,
        data: &dyn AsComponents,
    ) -> Result<(), ViewerError> {
        let chunk = Chunk::builder(path)
            .with_archetype(RowId::new(), TimePoint::default(), data)
            .build()
            .map_err(ViewerError::rerun)?;
        self.pending.push(chunk);
        Ok(())
    }

    /// Send `columns` on `time` as one chunk ([`columns_chunk`]).
    pub(super) fn send_chunk(
        &mut self,
        path: &str,
        time: &TimeColumn,
        columns: impl IntoIterator<Item = SerializedComponentColumn>,
    ) -> Result<(), ViewerError> {
        let chunk = columns_chunk(path, time, columns)?;
        self.pending.push(chunk);
        Ok(())
    }

    /// Hand the chunks built so far to the SDK's stream.
    pub(super) fn send_pending(&mut self) -> Result<(), ViewerError> {
        let chunks = std::mem::take(&mut self.pending);
        let rec = self.stream()?;
        for c in chunks {
            rec.send_chunk(c);
        }
        Ok(())
    }

    /// A series: `values` per row (`per_row` scalars each), styled by `lines` (static,
    /// logged with the entity's first block unless logged already).
    pub(super) fn send_series(
        &mut self,
        path: &str,
        time: &TimeColumn,
        per_row: usize,
        values: impl IntoIterator<Item = f64>,
        lines: impl FnOnce() -> SeriesLines,
    ) -> Result<(), ViewerError> {
        self.style_once(path, lines)?;
        self.send_values(path, time, per_row, values)
    }

    /// The data of a series entity: `values` per row (`per_row` scalars each).
    pub(super) fn send_values(
        &mut self,
        path: &str,
        time: &TimeColumn,
        per_row: usize,
        values: impl IntoIterator<Item = f64>,
    ) -> Result<(), ViewerError> {
        let chunk = series_chunk(path, time, per_row, values)?;
        self.pending.push(chunk);
        Ok(())
    }

    /// The data of many series entities, one scalar per row each: each chunk handed to
    /// the SDK's stream as soon as it is built (its file writer encodes while the next is
    /// built).
    pub(super) fn send_series_all(
        &self,
        series: &[(String, &TimeColumn, &[f64])],
    ) -> Result<(), ViewerError> {
        let rec = self.stream()?;
        for (path, time, values) in series {
            rec.send_chunk(series_chunk(path, time, 1, values.iter().copied())?);
        }
        Ok(())
    }
}

/// `columns` of `path` on `time` as one chunk. The rows are in time order already
/// (validated), so the chunk is built directly with sequential row ids (`send_columns`
/// would sort a permutation of the rows first).
fn columns_chunk(
    path: &str,
    time: &TimeColumn,
    columns: impl IntoIterator<Item = SerializedComponentColumn>,
) -> Result<Chunk, ViewerError> {
    let n = time.num_rows();
    let row_ids: Vec<RowId> = std::iter::successors(Some(RowId::new()), |r| Some(r.next()))
        .take(n)
        .collect();
    let timelines = std::iter::once((*time.timeline().name(), time.clone())).collect();
    let components = columns.into_iter().collect();
    Chunk::from_native_row_ids(
        ChunkId::new(),
        path.into(),
        Some(true),
        &row_ids,
        timelines,
        components,
    )
    .map_err(ViewerError::rerun)
}

/// The chunk of a series entity: `values` per row of `time` (`per_row` scalars each).
fn series_chunk(
    path: &str,
    time: &TimeColumn,
    per_row: usize,
    values: impl IntoIterator<Item = f64>,
) -> Result<Chunk, ViewerError> {
    let n = time.num_rows();
    let cols = Scalars::new(values)
        .columns(std::iter::repeat_n(per_row, n))
        .map_err(ViewerError::rerun)?;
    columns_chunk(path, time, cols)
}
