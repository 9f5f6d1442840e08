//! Reading a recording back (with the SDK's own `.rrd` decoder, no viewer needed): which
//! entities it holds, how many rows each has, and their values. Used by the tests and by
//! `excite view --list`.

use std::collections::{BTreeMap, BTreeSet};
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::task::{Context, Poll, Wake, Waker};

use rerun::external::re_log_encoding::{
    DecoderApp, RrdFooter, RrdManifest, read_chunks, read_rrd_footer,
};
use rerun::external::re_log_types::{LogMsg, StoreKind};
use rerun::external::re_sdk_types::blueprint::archetypes::{ViewBlueprint, ViewContents};
use rerun::log::{Chunk, ChunkId};
use rerun::{BarChart, Points2D, Scalars, SeriesLines, Tensor, TextLog, TimelineName};

use crate::ViewerError;

/// Run `fut` to completion on this thread. The SDK's footer and chunk readers are
/// `async` over a file read synchronously, so this returns at the first poll.
fn block_on<F: Future>(fut: F) -> F::Output {
    struct Unpark(std::thread::Thread);
    impl Wake for Unpark {
        fn wake(self: Arc<Self>) {
            self.0.unpark();
        }
    }
    let waker = Waker::from(Arc::new(Unpark(std::thread::current())));
    let mut cx = Context::from_waker(&waker);
    let mut fut = std::pin::pin!(fut);
    loop {
        if let Poll::Ready(out) = fut.as_mut().poll(&mut cx) {
            return out;
        }
        std::thread::park();
    }
}

/// The footer of the recording at `path`, read as the viewer reads it: the stream footer
/// at the end of the file, the footer message it points at (checksum verified) and its
/// manifests (the SDK's cheap consistency checks passed).
pub(crate) fn read_footer(path: &Path) -> Result<RrdFooter, String> {
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let footer = block_on(read_rrd_footer(&file))
        .map_err(|e| format!("footer: {e}"))?
        .ok_or("no RRD footer")?;
    for (store, m) in &footer.manifests {
        m.sanity_check_cheap()
            .map_err(|e| format!("footer of {store:?}: {e}"))?;
    }
    Ok(footer)
}

/// What one entity holds.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct EntitySummary {
    /// Rows with a time (over all chunks).
    pub temporal_rows: usize,
    /// Static rows.
    pub static_rows: usize,
    /// Component identifiers (e.g. `Scalars:scalars`).
    pub components: BTreeSet<String>,
    /// Rows in which each component has a value (its columns are sparse).
    pub component_rows: BTreeMap<String, usize>,
    /// Timelines (e.g. `sim_time`).
    pub timelines: BTreeSet<String>,
}

/// A view of the recording's blueprint.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BlueprintViewInfo {
    /// View class (`TimeSeries`, `BarChart`, `Tensor`, `2D`, `TextLog`, `TextDocument`).
    pub class: String,
    /// Display name.
    pub name: String,
    /// Space origin.
    pub origin: String,
    /// Query expressions (`+ /case1/avr/G3/dw`, `$origin/**`).
    pub contents: Vec<String>,
}

/// A decoded `.rrd` file.
#[derive(Debug, Clone)]
pub struct RrdFile {
    path: PathBuf,
    recording: Vec<Chunk>,
    blueprint: Vec<Chunk>,
    application_ids: BTreeSet<String>,
    recordings: BTreeSet<String>,
    /// Chunk ids decoded, per store.
    decoded: BTreeMap<String, BTreeSet<ChunkId>>,
    /// The manifests of the footer message met at the end of the stream: chunk ids
    /// indexed per store, or why a manifest is unusable.
    footer: Vec<(String, Result<BTreeSet<ChunkId>, String>)>,
}

fn strings_of(chunk: &Chunk, component: rerun::ComponentIdentifier) -> Vec<Vec<String>> {
    chunk
        .iter_slices::<String>(component)
        .map(|v| v.into_iter().map(|s| s.to_string()).collect())
        .collect()
}

impl RrdFile {
    /// Decode every message of `path`.
    pub fn read(path: &Path) -> Result<Self, ViewerError> {
        let bad = |reason: String| ViewerError::ReadFile {
            path: path.to_path_buf(),
            reason,
        };
        crate::launch::check_rrd_magic(path)?;
        let file = std::fs::File::open(path).map_err(|e| bad(e.to_string()))?;
        let mut out = RrdFile {
            path: path.to_path_buf(),
            recording: Vec::new(),
            blueprint: Vec::new(),
            application_ids: BTreeSet::new(),
            recordings: BTreeSet::new(),
            decoded: BTreeMap::new(),
            footer: Vec::new(),
        };
        let mut messages = DecoderApp::decode_lazy(BufReader::new(file));
        for msg in &mut messages {
            let msg = msg.map_err(|e| bad(e.to_string()))?;
            match msg {
                LogMsg::SetStoreInfo(info) => {
                    let id = &info.info.store_id;
                    out.application_ids.insert(id.application_id().to_string());
                    if id.kind() == StoreKind::Recording {
                        out.recordings.insert(id.recording_id().to_string());
                    }
                }
                LogMsg::ArrowMsg(store, arrow) => {
                    let chunk = Chunk::from_arrow_msg(&arrow).map_err(|e| bad(e.to_string()))?;
                    out.decoded
                        .entry(format!("{store:?}"))
                        .or_default()
                        .insert(chunk.id());
                    match store.kind() {
                        StoreKind::Recording => out.recording.push(chunk),
                        StoreKind::Blueprint => out.blueprint.push(chunk),
                    }
                }
                LogMsg::BlueprintActivationCommand(_) => {}
            }
        }
        let manifests = messages
            .rrd_manifests()
            .map_err(|e| bad(format!("footer: {e}")))?;
        for m in manifests {
            let ids = m
                .sanity_check_cheap()
                .and_then(|()| m.sanity_check_heavy())
                .and_then(|()| m.col_chunk_id().map(Iterator::collect))
                .map_err(|e| e.to_string());
            out.footer.push((format!("{:?}", m.store_id), ids));
        }
        Ok(out)
    }

    /// Check the file's footer (the RRD manifests that `rerun rrd verify` requires and the
    /// viewer uses to load chunks lazily), with the SDK's own readers and checks:
    /// - the footer message at the end of the stream holds one manifest per store that has
    ///   chunks, each passing the SDK's consistency checks (columns, Sorbet-schema hash)
    ///   and indexing exactly the chunks decoded from that store;
    /// - the footer found from the end of the file (stream footer, checksum), as the
    ///   viewer finds it, is that footer;
    /// - every chunk it indexes is read back where the footer says (the SDK's lazy chunk
    ///   reader) and is the chunk the footer describes (id, entity, rows).
    ///
    /// Returns the number of chunks indexed.
    pub fn verify_footer(&self) -> Result<usize, String> {
        let where_ = self.path.display();
        if self.footer.is_empty() {
            return Err(format!("{where_}: no RRD footer"));
        }
        let mut indexed = BTreeMap::new();
        for (store, ids) in &self.footer {
            let ids = ids
                .as_ref()
                .map_err(|e| format!("{where_}: footer of {store}: {e}"))?;
            if indexed.insert(store.clone(), ids.clone()).is_some() {
                return Err(format!("{where_}: two footers for {store}"));
            }
        }
        let count = |m: &BTreeMap<String, BTreeSet<ChunkId>>| {
            m.iter()
                .map(|(s, ids)| format!("{s}: {}", ids.len()))
                .collect::<Vec<_>>()
        };
        if indexed != self.decoded {
            return Err(format!(
                "{where_}: the footer indexes {:?} chunks per store, the file holds {:?}",
                count(&indexed),
                count(&self.decoded)
            ));
        }
        let footer = read_footer(&self.path).map_err(|e| format!("{where_}: {e}"))?;
        let file = std::fs::File::open(&self.path).map_err(|e| format!("{where_}: {e}"))?;
        let mut from_end = BTreeMap::new();
        for (store, raw) in &footer.manifests {
            let store = format!("{store:?}");
            let bad = |e: String| format!("{where_}: chunks of {store}: {e}");
            let m = RrdManifest::try_new(raw).map_err(|e| bad(e.to_string()))?;
            let ids = m.col_chunk_ids();
            let chunks = block_on(read_chunks(&file, &m, ids)).map_err(|e| bad(e.to_string()))?;
            // The chunks come back in file order: match them by id.
            let by_id: BTreeMap<ChunkId, &Chunk> = chunks.iter().map(|c| (c.id(), &**c)).collect();
            let rows = ids
                .iter()
                .zip(m.col_chunk_entity_path())
                .zip(m.col_chunk_num_rows());
            for ((id, entity), &n) in rows {
                let c = by_id
                    .get(id)
                    .ok_or_else(|| bad(format!("chunk {id} is not where the footer says")))?;
                if *c.entity_path() != entity || c.num_rows() as u64 != n {
                    return Err(bad(format!(
                        "chunk {id}: the footer says {entity} with {n} rows, the file holds {} \
                         with {}",
                        c.entity_path(),
                        c.num_rows()
                    )));
                }
            }
            from_end.insert(store, ids.iter().copied().collect::<BTreeSet<_>>());
        }
        if from_end != indexed {
            return Err(format!(
                "{where_}: the footer at the end of the file indexes {:?} chunks per store, \
                 the footer message of the stream {:?}",
                count(&from_end),
                count(&indexed)
            ));
        }
        Ok(indexed.values().map(BTreeSet::len).sum())
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Application ids of the stores in the file.
    pub fn application_ids(&self) -> &BTreeSet<String> {
        &self.application_ids
    }

    /// Number of recordings (not counting blueprints).
    pub fn n_recordings(&self) -> usize {
        self.recordings.len()
    }

    /// Every entity of the recording with what it holds (Rerun's own `__properties`
    /// entities excluded).
    pub fn entities(&self) -> BTreeMap<String, EntitySummary> {
        let mut map: BTreeMap<String, EntitySummary> = BTreeMap::new();
        for c in &self.recording {
            let path = c.entity_path().to_string();
            if path.starts_with("/__") {
                continue;
            }
            let e = map.entry(path).or_default();
            if c.is_static() {
                e.static_rows += c.num_rows();
            } else {
                e.temporal_rows += c.num_rows();
            }
            for d in c.component_descriptors() {
                let name = d.component.to_string();
                let rows = c.num_events_for_component(d.component).unwrap_or(0);
                *e.component_rows.entry(name.clone()).or_default() += rows as usize;
                e.components.insert(name);
            }
            for t in c.timelines().keys() {
                e.timelines.insert(t.to_string());
            }
        }
        map
    }

    fn chunks_of<'a>(&'a self, entity: &'a str) -> impl Iterator<Item = &'a Chunk> + 'a {
        self.recording
            .iter()
            .filter(move |c| c.entity_path().to_string() == entity)
    }

    /// The scalar rows of `entity` on `timeline`: (time \[s\], values), sorted by time
    /// (stable: equal times keep their logged order).
    pub fn scalars(&self, entity: &str, timeline: &str) -> Vec<(f64, Vec<f64>)> {
        let id = Scalars::descriptor_scalars().component;
        let Ok(tl) = TimelineName::try_new(timeline) else {
            return Vec::new();
        };
        let mut rows = Vec::new();
        for c in self.chunks_of(entity).filter(|c| !c.is_static()) {
            let Some(times) = c.timelines().get(&tl) else {
                continue;
            };
            let times = times.times_raw();
            for (t, v) in times.iter().zip(c.iter_slices::<f64>(id)) {
                rows.push((*t as f64 * 1e-9, v.to_vec()));
            }
        }
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        rows
    }

    /// The first non-empty batch of a component of `entity`: static chunks first, then
    /// temporal chunks in file order (the style this crate logs sits in the first row
    /// of an entity's first chunk).
    fn first_batch<T>(&self, entity: &str, f: impl Fn(&Chunk) -> Vec<Vec<T>>) -> Vec<T> {
        let (st, tmp): (Vec<&Chunk>, Vec<&Chunk>) =
            self.chunks_of(entity).partition(|c| c.is_static());
        st.into_iter()
            .chain(tmp)
            .flat_map(f)
            .find(|v| !v.is_empty())
            .unwrap_or_default()
    }

    /// The legend names of a series entity (its `SeriesLines` names).
    pub fn series_names(&self, entity: &str) -> Vec<String> {
        let id = SeriesLines::descriptor_names().component;
        self.first_batch(entity, |c| strings_of(c, id))
    }

    /// The legend colours of a series entity (its `SeriesLines` colours), as RGBA.
    pub fn series_colors(&self, entity: &str) -> Vec<[u8; 4]> {
        let id = SeriesLines::descriptor_colors().component;
        self.first_batch(entity, |c| {
            c.iter_component::<rerun::components::Color>(id)
                .map(|b| b.iter().map(|c| c.to_array()).collect::<Vec<_>>())
                .collect()
        })
    }

    /// The text-log entries of `entity`: (time \[s\], level, text), sorted by time.
    pub fn text_log(&self, entity: &str, timeline: &str) -> Vec<(f64, String, String)> {
        let text = TextLog::descriptor_text().component;
        let level = TextLog::descriptor_level().component;
        let Ok(tl) = TimelineName::try_new(timeline) else {
            return Vec::new();
        };
        let mut rows = Vec::new();
        for c in self.chunks_of(entity) {
            let Some(times) = c.timelines().get(&tl) else {
                continue;
            };
            let texts = strings_of(c, text);
            let levels = strings_of(c, level);
            for (k, t) in times.times_raw().iter().enumerate() {
                rows.push((
                    *t as f64 * 1e-9,
                    levels
                        .get(k)
                        .and_then(|l| l.first())
                        .cloned()
                        .unwrap_or_default(),
                    texts
                        .get(k)
                        .and_then(|l| l.first())
                        .cloned()
                        .unwrap_or_default(),
                ));
            }
        }
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        rows
    }

    /// The static text of a `TextDocument` entity.
    pub fn text_document(&self, entity: &str) -> Option<String> {
        let id = rerun::TextDocument::descriptor_text().component;
        self.chunks_of(entity)
            .filter(|c| c.is_static())
            .flat_map(|c| strings_of(c, id))
            .last()
            .and_then(|v| v.into_iter().next())
    }

    fn tensor_component(
        &self,
        entity: &str,
        id: rerun::ComponentIdentifier,
    ) -> Option<(Vec<u64>, Vec<f64>)> {
        let data = self
            .chunks_of(entity)
            .flat_map(|c| {
                c.iter_component::<rerun::components::TensorData>(id)
                    .collect::<Vec<_>>()
            })
            .filter_map(|batch| batch.first().cloned())
            .last()?;
        let t = data.0;
        let values = match &t.buffer {
            rerun::TensorBuffer::F64(b) => b.to_vec(),
            _ => return None,
        };
        Some((t.shape().to_vec(), values))
    }

    /// The values of a `BarChart` entity (f64 bars).
    pub fn bar_chart(&self, entity: &str) -> Option<Vec<f64>> {
        self.tensor_component(entity, BarChart::descriptor_values().component)
            .map(|(_, v)| v)
    }

    /// Shape and values (row-major) of an f64 `Tensor` entity.
    pub fn tensor(&self, entity: &str) -> Option<(Vec<u64>, Vec<f64>)> {
        self.tensor_component(entity, Tensor::descriptor_data().component)
    }

    /// Positions and labels of a `Points2D` entity.
    pub fn points2d(&self, entity: &str) -> Option<(Vec<[f32; 2]>, Vec<String>)> {
        let pos = Points2D::descriptor_positions().component;
        let lab = Points2D::descriptor_labels().component;
        let c = self.chunks_of(entity).last()?;
        let positions: Vec<[f32; 2]> = c
            .iter_component::<rerun::components::Position2D>(pos)
            .flat_map(|b| b.iter().map(|p| [p.x(), p.y()]).collect::<Vec<_>>())
            .collect();
        let labels = strings_of(c, lab).into_iter().flatten().collect();
        Some((positions, labels))
    }

    /// Whether the file holds a blueprint.
    pub fn has_blueprint(&self) -> bool {
        !self.blueprint.is_empty()
    }

    /// The views of the blueprint(s) in the file.
    pub fn blueprint_views(&self) -> Vec<BlueprintViewInfo> {
        let class_id = ViewBlueprint::descriptor_class_identifier().component;
        let name_id = ViewBlueprint::descriptor_display_name().component;
        let origin_id = ViewBlueprint::descriptor_space_origin().component;
        let query_id = ViewContents::descriptor_query().component;
        let mut views: BTreeMap<String, BlueprintViewInfo> = BTreeMap::new();
        for c in &self.blueprint {
            let path = c.entity_path().to_string();
            let first = |id| strings_of(c, id).into_iter().flatten().next();
            if let Some(class) = first(class_id) {
                let v = views.entry(path.clone()).or_default();
                v.class = class;
                v.name = first(name_id).unwrap_or_default();
                v.origin = first(origin_id).unwrap_or_default();
            }
            if let Some(view) = path.strip_suffix("/ViewContents") {
                let q: Vec<String> = strings_of(c, query_id).into_iter().flatten().collect();
                if !q.is_empty() {
                    views.entry(view.to_string()).or_default().contents = q;
                }
            }
        }
        views
            .into_values()
            .filter(|v| !v.class.is_empty())
            .collect()
    }

    /// A listing for humans: one line per entity with its rows and components.
    pub fn listing(&self) -> String {
        let mut s = String::new();
        for (path, e) in self.entities() {
            let rows = match (e.temporal_rows, e.static_rows) {
                (t, 0) => format!("{t} rows"),
                (0, st) => format!("static ({st})"),
                (t, st) => format!("{t} rows + static ({st})"),
            };
            let comps: Vec<&str> = e.components.iter().map(String::as_str).collect();
            s.push_str(&format!("{path}  {rows}  [{}]\n", comps.join(", ")));
        }
        s
    }
}
