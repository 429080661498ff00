//! Writing what the scan kept into a new chunked, indexed MCAP.

#[allow(clippy::wildcard_imports)]
use super::*;

/// What the rewrite kept.
#[derive(Debug, Default)]
pub(super) struct Written {
    pub(super) messages: u64,
    pub(super) topics: BTreeMap<String, u64>,
    pub(super) schemas: u64,
    pub(super) channels: u64,
    pub(super) metadata: u64,
    pub(super) attachments: u64,
    pub(super) crc_mismatches: u64,
    pub(super) skipped_records: u64,
    pub(super) compression: &'static str,
}

/// A record kept before the output's writer exists (its compression is not known until the
/// first chunk or message).
pub(super) enum Pending {
    Schema(SchemaHeader, Vec<u8>),
    Channel(records::Channel),
    Metadata(Metadata),
    Attachment(AttachmentHeader, Vec<u8>),
}

/// The output being written: the `mcap` writer, created at the first chunk (with that chunk's
/// compression) or the first message outside chunks (uncompressed chunks), and the ids it knows.
pub(super) struct Rewrite<W: Write + Seek> {
    pub(super) sink: Option<W>,
    pub(super) writer: Option<Writer<W>>,
    pub(super) header: Option<records::Header>,
    pub(super) pending: Vec<Pending>,
    /// Topic of each channel id the writer accepted.
    pub(super) channels: BTreeMap<u16, String>,
    pub(super) schemas: BTreeSet<u16>,
    pub(super) written: Written,
}

impl<W: Write + Seek> Rewrite<W> {
    pub(super) fn new(sink: W) -> Self {
        Self {
            sink: Some(sink),
            writer: None,
            header: None,
            pending: Vec::new(),
            channels: BTreeMap::new(),
            schemas: BTreeSet::new(),
            written: Written::default(),
        }
    }

    /// A chunk begins; the first one decides the output's compression.
    pub(super) fn chunk_started(&mut self, compression: &str) -> Result<(), McapError> {
        if self.writer.is_some() {
            return Ok(());
        }
        let (compression, name) = match compression {
            "" => (None, ""),
            "lz4" => (Some(Compression::Lz4), "lz4"),
            // zstd, and what cannot be decoded anyway: the simulator's choice.
            _ => (Some(Compression::Zstd), "zstd"),
        };
        self.start(compression, name)
    }

    pub(super) fn start(
        &mut self,
        compression: Option<Compression>,
        name: &'static str,
    ) -> Result<(), McapError> {
        let Some(sink) = self.sink.take() else {
            return Ok(());
        };
        let header = self.header.take().unwrap_or(records::Header {
            profile: String::new(),
            library: String::new(),
        });
        let writer = WriteOptions::new()
            .profile(header.profile)
            .library(header.library)
            .compression(compression)
            .compression_level(1)
            // One compression thread: the output is then a function of the input alone.
            .compression_threads(0)
            // The simulator's chunks, so a recovered log reads like one that was not killed.
            .chunk_size(Some(crate::CHUNK_SIZE))
            .create(sink)?;
        self.writer = Some(writer);
        self.written.compression = name;
        for pending in std::mem::take(&mut self.pending) {
            match pending {
                Pending::Schema(header, data) => self.schema(header, data)?,
                Pending::Channel(channel) => self.channel(channel)?,
                Pending::Metadata(metadata) => self.metadata(metadata)?,
                Pending::Attachment(header, data) => self.attachment(header, data)?,
            }
        }
        Ok(())
    }

    /// Handles a schema, channel, message, metadata or attachment record (others are ignored);
    /// `false` if it could not be parsed.
    pub(super) fn record(&mut self, opcode: u8, body: &[u8]) -> Result<bool, McapError> {
        match opcode {
            op::SCHEMA => match parse_schema(body) {
                Some((header, data)) => self.schema(header, data.to_vec())?,
                None => return Ok(false),
            },
            op::CHANNEL => match parse_channel(body) {
                Some(channel) => self.channel(channel)?,
                None => return Ok(false),
            },
            op::MESSAGE => match parse_message(body) {
                Some((header, data)) => self.message(&header, data)?,
                None => return Ok(false),
            },
            op::METADATA => match parse_metadata(body) {
                Some(metadata) => self.metadata(metadata)?,
                None => return Ok(false),
            },
            op::ATTACHMENT => match parse_attachment(body) {
                Some((header, data, crc_matches)) => {
                    if !crc_matches {
                        self.written.crc_mismatches += 1;
                    }
                    self.attachment(header, data.to_vec())?;
                }
                None => return Ok(false),
            },
            _ => {}
        }
        Ok(true)
    }

    /// Counts a record the writer refused for its contents; passes on any other error.
    pub(super) fn refused(
        &mut self,
        result: Result<u16, McapError>,
    ) -> Result<Option<u16>, McapError> {
        match result {
            Ok(id) => Ok(Some(id)),
            Err(
                McapError::ConflictingSchemas(_)
                | McapError::ConflictingChannels(_)
                | McapError::InvalidSchemaId
                | McapError::UnknownSchema(..),
            ) => {
                self.written.skipped_records += 1;
                Ok(None)
            }
            Err(error) => Err(error),
        }
    }

    pub(super) fn schema(&mut self, header: SchemaHeader, data: Vec<u8>) -> Result<(), McapError> {
        let Some(writer) = self.writer.as_mut() else {
            self.pending.push(Pending::Schema(header, data));
            return Ok(());
        };
        let added = writer.add_schema_with_id(header.id, &header.name, &header.encoding, &data);
        if let Some(id) = self.refused(added)?
            && self.schemas.insert(id)
        {
            self.written.schemas += 1;
        }
        Ok(())
    }

    pub(super) fn channel(&mut self, channel: records::Channel) -> Result<(), McapError> {
        let Some(writer) = self.writer.as_mut() else {
            self.pending.push(Pending::Channel(channel));
            return Ok(());
        };
        let added = writer.add_channel_with_id(
            channel.id,
            channel.schema_id,
            &channel.topic,
            &channel.message_encoding,
            &channel.metadata,
        );
        if let Some(id) = self.refused(added)?
            && self.channels.insert(id, channel.topic).is_none()
        {
            self.written.channels += 1;
        }
        Ok(())
    }

    pub(super) fn message(&mut self, header: &MessageHeader, data: &[u8]) -> Result<(), McapError> {
        let Some(topic) = self.channels.get(&header.channel_id) else {
            // No writer yet means no channel yet either: an orphan.
            self.written.skipped_records += 1;
            return Ok(());
        };
        let topic = topic.clone();
        let writer = match self.writer.as_mut() {
            Some(writer) => writer,
            None => {
                self.start(None, "")?;
                let Some(writer) = self.writer.as_mut() else {
                    return Ok(());
                };
                writer
            }
        };
        writer.write_to_known_channel(header, data)?;
        self.written.messages += 1;
        *self.written.topics.entry(topic).or_default() += 1;
        Ok(())
    }

    pub(super) fn metadata(&mut self, metadata: Metadata) -> Result<(), McapError> {
        let Some(writer) = self.writer.as_mut() else {
            self.pending.push(Pending::Metadata(metadata));
            return Ok(());
        };
        writer.write_metadata(&metadata)?;
        self.written.metadata += 1;
        Ok(())
    }

    pub(super) fn attachment(
        &mut self,
        header: AttachmentHeader,
        data: Vec<u8>,
    ) -> Result<(), McapError> {
        let Some(writer) = self.writer.as_mut() else {
            self.pending.push(Pending::Attachment(header, data));
            return Ok(());
        };
        writer.attach(&mcap::Attachment {
            log_time: header.log_time,
            create_time: header.create_time,
            name: header.name,
            media_type: header.media_type,
            data: data.into(),
        })?;
        self.written.attachments += 1;
        Ok(())
    }

    /// Writes the summary and footer; hands back the sink and what was kept.
    pub(super) fn finish(mut self) -> Result<(W, Written), McapError> {
        if self.writer.is_none() {
            self.start(None, "")?;
        }
        let Some(mut writer) = self.writer.take() else {
            return Err(McapError::Io(io::Error::other(
                "the MCAP writer was not started",
            )));
        };
        writer.finish()?;
        Ok((writer.into_inner(), self.written))
    }
}

// Record layouts from the MCAP specification (https://mcap.dev/spec). Fields appended by a
// later version of the format are ignored, as the specification asks.
