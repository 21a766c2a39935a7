//! Typed publishers and subscribers. Every put carries its schema name in the Zenoh encoding
//! (`application/protobuf;gait.v1.ImuRaw`), so a recorder can describe any topic by itself.
use std::marker::PhantomData;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use gait_schemas::BusMessage;
use zenoh::bytes::Encoding;
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::pubsub::Subscriber;
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;

use crate::{BusError, Counters, zerr};

/// Capacity of a subscriber's queue. When full, Zenoh back-pressures the sender (`Block`)
/// rather than dropping.
pub const INBOX_CAPACITY: usize = 16 * 1024;

/// Schema name carried by a sample's encoding, e.g. `gait.v1.ImuRaw`.
pub fn schema_of(sample: &Sample) -> Option<String> {
    let text = sample.encoding().to_string();
    let (_, schema) = text.split_once(';')?;
    (!schema.is_empty()).then(|| schema.to_owned())
}

fn protobuf_encoding(schema: &str) -> Encoding {
    Encoding::APPLICATION_PROTOBUF.with_schema(schema.to_owned())
}

/// Publisher of one typed stream. It numbers the messages it sends (header.seq from 0) and fills
/// in the device id, so subscribers can count losses.
pub struct Publisher<T> {
    inner: zenoh::pubsub::Publisher<'static>,
    next_seq: u64,
    device: String,
    counters: Arc<Counters>,
    key: String,
    _message: PhantomData<fn(T)>,
}

impl<T: BusMessage> Publisher<T> {
    pub(crate) async fn declare(
        session: &zenoh::Session,
        key: &str,
        device: &str,
        counters: Arc<Counters>,
    ) -> Result<Self, BusError> {
        let inner = session
            .declare_publisher(key.to_owned())
            .encoding(protobuf_encoding(&T::full_name()))
            // Never drop silently: a slow subscriber slows the publisher down instead.
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(zerr)?;
        Ok(Publisher {
            inner,
            next_seq: 0,
            device: device.to_owned(),
            counters,
            key: key.to_owned(),
            _message: PhantomData,
        })
    }

    pub fn key(&self) -> &str {
        &self.key
    }

    /// Stamps `header.seq` (and the device id, when empty) and sends the message.
    pub async fn put(&mut self, message: &mut T) -> Result<(), BusError> {
        message.number(self.next_seq, &self.device);
        self.next_seq += 1;
        self.inner
            .put(message.encode_to_vec())
            .await
            .map_err(zerr)?;
        self.counters.messages_out.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    /// Whether at least one subscriber currently matches this publisher.
    pub async fn has_subscribers(&self) -> Result<bool, BusError> {
        Ok(self.inner.matching_status().await.map_err(zerr)?.matching())
    }
}

/// Publisher of already-encoded messages (replay, Foxglove messages without our header).
pub struct RawPublisher {
    inner: zenoh::pubsub::Publisher<'static>,
    counters: Arc<Counters>,
}

impl RawPublisher {
    pub(crate) async fn declare(
        session: &zenoh::Session,
        key: &str,
        schema: &str,
        counters: Arc<Counters>,
    ) -> Result<Self, BusError> {
        let inner = session
            .declare_publisher(key.to_owned())
            .encoding(protobuf_encoding(schema))
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(zerr)?;
        Ok(RawPublisher { inner, counters })
    }

    pub async fn put(&self, bytes: impl Into<Vec<u8>>) -> Result<(), BusError> {
        self.inner.put(bytes.into()).await.map_err(zerr)?;
        self.counters.messages_out.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    pub async fn has_subscribers(&self) -> Result<bool, BusError> {
        Ok(self.inner.matching_status().await.map_err(zerr)?.matching())
    }
}

pub use gait_model::SequenceTracker;

/// A decoded message with where it came from.
pub struct Received<T> {
    pub key: String,
    pub message: T,
    /// Messages missing on this key just before this one.
    pub missing_before: u64,
}

/// Typed subscriber: decodes, checks the schema name and sequence numbers, and counts what it
/// cannot use (decode errors, wrong schema) instead of failing.
pub struct Inbox<T> {
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    sequences: SequenceTracker,
    counters: Arc<Counters>,
    schema: String,
    _message: PhantomData<fn() -> T>,
}

impl<T: BusMessage> Inbox<T> {
    pub(crate) async fn declare(
        session: &zenoh::Session,
        key: &str,
        counters: Arc<Counters>,
    ) -> Result<Self, BusError> {
        let subscriber = session
            .declare_subscriber(key.to_owned())
            .with(FifoChannel::new(INBOX_CAPACITY))
            .await
            .map_err(zerr)?;
        Ok(Inbox {
            subscriber,
            sequences: SequenceTracker::default(),
            counters,
            schema: T::full_name(),
            _message: PhantomData,
        })
    }

    /// Next usable message; `None` when the session is closed.
    pub async fn recv(&mut self) -> Option<Received<T>> {
        loop {
            let sample = self.subscriber.recv_async().await.ok()?;
            self.counters.messages_in.fetch_add(1, Ordering::Relaxed);
            if let Some(schema) = schema_of(&sample)
                && schema != self.schema
            {
                self.counters.count("wrong_schema", 1.0);
                self.counters.dropped.fetch_add(1, Ordering::Relaxed);
                continue;
            }
            let message = match T::decode(sample.payload().to_bytes().as_ref()) {
                Ok(message) => message,
                Err(_) => {
                    self.counters.decode_errors.fetch_add(1, Ordering::Relaxed);
                    continue;
                }
            };
            let key = sample.key_expr().as_str().to_owned();
            let seq = message.seq().unwrap_or(0);
            let resets = self.sequences.resets;
            let missing_before = self.sequences.observe(&key, seq);
            if self.sequences.resets > resets {
                self.counters.count("sequence_resets", 1.0);
                tracing::warn!(
                    "{key}: the sequence started again at {seq} (its publisher restarted)"
                );
            }
            self.counters
                .sequence_gaps
                .fetch_add(missing_before, Ordering::Relaxed);
            return Some(Received {
                key,
                message,
                missing_before,
            });
        }
    }
}
