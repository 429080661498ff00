//! The parameter client (`dfmav param list|get|set LINK`): reads and writes the flight
//! computer's parameters between flights ([`dfmav_link::param`], `docs/hil.md`,
//! "Parameters").
//!
//! The flight computer's precision is not known beforehand: the first request goes in `f32`,
//! then in `f64` (a flight computer drops a frame of the other precision unanswered); the one
//! that answers is used from then on.

use std::time::{Duration, Instant};

use dfmav_link::upload::Text;
use dfmav_link::{
    Frame, FrameReader, LinkKey, MAX_WIRE_LEN, ParamOp, ParamReply, ParamRequest, ParamStatus,
    Precision, Signature, Signer, WireReal, encode, encode_signed,
};

use crate::client::{now_micros, session_id};
use crate::{LinkError, Transport};

/// One parameter as the flight computer answered it.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    /// Its name (`params.mass`).
    pub name: String,
    /// Its value, in the flight computer's precision, widened.
    pub value: f64,
}

/// What a request gave.
#[derive(Clone, Debug, PartialEq)]
pub struct Answer {
    /// The parameter, for a get or a set.
    pub parameter: Option<Parameter>,
    /// The flight computer's parameter hash after the request.
    pub parameter_hash: u64,
    /// How many parameters it has.
    pub count: usize,
    /// Its precision.
    pub precision: Precision,
}

/// A parameter client over a transport.
pub struct ParamClient {
    transport: Box<dyn Transport>,
    address: String,
    signer: Option<Signer>,
    session: u32,
    timeout: Duration,
    precision: Option<Precision>,
}

impl ParamClient {
    /// A client of the flight computer at the other end of `transport` (`address` for the
    /// messages), waiting `timeout` for each answer, signing with `key`.
    #[must_use]
    pub fn new(
        transport: Box<dyn Transport>,
        address: &str,
        key: Option<LinkKey>,
        timeout: Duration,
    ) -> Self {
        Self {
            transport,
            address: address.to_owned(),
            signer: key.map(Signer::new),
            session: session_id(),
            timeout,
            precision: None,
        }
    }

    /// Every parameter, in index order, and the hash.
    ///
    /// # Errors
    /// As [`ParamClient::get`].
    pub fn list(&mut self) -> Result<(Vec<Parameter>, Answer), LinkError> {
        let mut all = Vec::new();
        let mut last = None;
        for index in 0..=u8::MAX {
            let answer = self.ask(ParamOp::Get, index, "", 0.0)?;
            match answer.parameter.clone() {
                Some(parameter) => all.push(parameter),
                None => {
                    last = Some(answer);
                    break;
                }
            }
            last = Some(answer);
        }
        let answer = last.ok_or_else(|| LinkError::Param("no parameter answered".into()))?;
        Ok((all, answer))
    }

    /// The parameter named `name`.
    ///
    /// # Errors
    /// No answer, an unknown name, a flight in progress, a transport error.
    pub fn get(&mut self, name: &str) -> Result<Answer, LinkError> {
        self.ask(ParamOp::Find, 0, name, 0.0)
    }

    /// Sets the parameter named `name` to `value` (rounded to the flight computer's precision).
    ///
    /// # Errors
    /// As [`ParamClient::get`], and a value the flight computer's validation refuses (its
    /// words).
    pub fn set(&mut self, name: &str, value: f64) -> Result<Answer, LinkError> {
        self.ask(ParamOp::Set, 0, name, value)
    }

    fn ask(&mut self, op: ParamOp, index: u8, name: &str, value: f64) -> Result<Answer, LinkError> {
        if name.len() > dfmav_link::upload::TEXT_MAX {
            return Err(LinkError::Param(format!("no parameter is named {name:?}")));
        }
        let precisions = match self.precision {
            Some(p) => vec![p],
            None => vec![Precision::F32, Precision::F64],
        };
        let mut answer = None;
        for precision in precisions {
            answer = match precision {
                Precision::F32 => self.exchange::<f32>(op, index, name, value)?,
                Precision::F64 => self.exchange::<f64>(op, index, name, value)?,
            };
            if answer.is_some() {
                self.precision = Some(precision);
                break;
            }
        }
        let (status, answer, text) = answer.ok_or_else(|| LinkError::Io {
            context: format!(
                "no answer from the flight computer at {} within {} s (is it listening on that link, idle (not in a flight){}?)",
                self.address,
                self.timeout.as_secs_f64(),
                if self.signer.is_some() {
                    ", with this key"
                } else {
                    ", without a link key"
                }
            ),
            source: std::io::Error::from(std::io::ErrorKind::TimedOut),
        })?;
        match status {
            ParamStatus::Value => Ok(answer),
            ParamStatus::Unknown if op == ParamOp::Get => Ok(answer),
            ParamStatus::Unknown => Err(LinkError::Param(format!(
                "the flight computer has no parameter {name:?} (`dfmav param list` names them)"
            ))),
            ParamStatus::Refused => Err(LinkError::Param(format!(
                "the flight computer refused {name} = {value}: {text}"
            ))),
            ParamStatus::Busy => Err(LinkError::Param(format!(
                "the flight computer is busy: {text}"
            ))),
        }
    }

    /// One request in precision `T` and its answer, `None` if none came within the timeout.
    fn exchange<T: WireReal>(
        &mut self,
        op: ParamOp,
        index: u8,
        name: &str,
        value: f64,
    ) -> Result<Option<(ParamStatus, Answer, String)>, LinkError> {
        let io = |context: &str, address: &str| {
            let context = format!("{context} {address}");
            move |source| LinkError::Io { context, source }
        };
        let mut text = Text::new();
        text.push(name);
        let frame = Frame::Param(ParamRequest {
            session: self.session,
            op,
            index,
            value: T::lit(value),
            name: text,
        });
        let mut wire = [0_u8; MAX_WIRE_LEN];
        let len = match self.signer.as_mut() {
            Some(signer) => {
                let timestamp = signer.next_timestamp(now_micros());
                encode_signed(&frame, signer.key(), timestamp, &mut wire)
            }
            None => encode(&frame, &mut wire),
        }
        .map_err(|e| LinkError::Param(format!("cannot encode the request: {e}")))?;
        self.transport
            .send(&wire[..len])
            .map_err(io("cannot send to", &self.address))?;
        let deadline = Instant::now() + self.timeout;
        let mut reader = FrameReader::new();
        let mut buffer = [0_u8; 4 * MAX_WIRE_LEN];
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            let n = self
                .transport
                .receive(&mut buffer, left)
                .map_err(io("the link failed:", &self.address))?;
            let key = self.signer.as_ref().map(Signer::key).copied();
            for &byte in &buffer[..n] {
                let Some(result) = reader.push_with::<T>(byte, key.as_ref()) else {
                    continue;
                };
                let Ok(received) = result else { continue };
                let Some(reply) = self.accept(received.signature, received.frame) else {
                    continue;
                };
                let parameter = (reply.status == ParamStatus::Value).then(|| Parameter {
                    name: reply.text.as_str().to_owned(),
                    value: reply.value.to_f64(),
                });
                return Ok(Some((
                    reply.status,
                    Answer {
                        parameter,
                        parameter_hash: reply.parameter_hash,
                        count: usize::from(reply.count),
                        precision: T::PRECISION,
                    },
                    reply.text.as_str().to_owned(),
                )));
            }
            if n == 0 {
                break;
            }
        }
        Ok(None)
    }

    /// The reply of this client's session, under the signature rule.
    fn accept<T: WireReal>(
        &mut self,
        signature: Signature,
        frame: Frame<T>,
    ) -> Option<ParamReply<T>> {
        let Frame::ParamReply(reply) = frame else {
            return None;
        };
        let signed = match (signature, self.signer.as_mut()) {
            (Signature::Unsigned, None) => true,
            (Signature::Verified(timestamp), Some(signer)) => signer.accept(timestamp).is_ok(),
            _ => false,
        };
        (signed && reply.session == self.session).then_some(reply)
    }
}

impl std::fmt::Debug for ParamClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ParamClient")
            .field("address", &self.address)
            .field("precision", &self.precision)
            .finish_non_exhaustive()
    }
}
