//! Reading a frame's fields: every field's range checked, the CRC and the signature.

#[allow(clippy::wildcard_imports)]
use super::*;

pub(super) fn read_state<T: WireReal>(r: &mut Reader<'_>) -> State<T> {
    State::from_array([r.real(), r.real(), r.real(), r.real(), r.real(), r.real()])
}

pub(super) fn read_contact<T: WireReal>(r: &mut Reader<'_>) -> ContactState<T> {
    ContactState {
        theta: r.real(),
        thetadot: r.real(),
        beta: r.real(),
        betadot: r.real(),
    }
}

/// The timestamp of a signed frame of `bytes` (the whole frame, its length checked) whose tag
/// checks with `key`.
pub(super) fn verify(bytes: &[u8], key: &LinkKey) -> Result<u64, DecodeError> {
    let tag_at = bytes.len().saturating_sub(8);
    let stamp_at = tag_at.saturating_sub(8);
    let word = |range: core::ops::Range<usize>| {
        bytes
            .get(range)
            .and_then(|b| <[u8; 8]>::try_from(b).ok())
            .map(u64::from_le_bytes)
            .ok_or(DecodeError::Signature)
    };
    let timestamp = word(stamp_at..tag_at)?;
    let tag = word(tag_at..bytes.len())?;
    let computed = key.tag(bytes.get(..tag_at).ok_or(DecodeError::Signature)?);
    // One comparison of the whole word: the time it takes does not tell how many bytes of a
    // forged tag were right.
    if (tag ^ computed) == 0 {
        Ok(timestamp)
    } else {
        Err(DecodeError::Signature)
    }
}

pub(super) fn read_hello(r: &mut Reader<'_>, precision: Precision) -> Result<Hello, DecodeError> {
    let session = r.u32();
    let period_nanos = r.i64();
    let plan_hash = r.u64();
    let parameter_hash = r.u64();
    let telemetry = match r.u8() {
        0 => false,
        1 => true,
        _ => return Err(DecodeError::Field("telemetry")),
    };
    Ok(Hello {
        precision,
        session,
        period_nanos,
        plan_hash,
        parameter_hash,
        telemetry,
    })
}

pub(super) fn read_reply(
    r: &mut Reader<'_>,
    precision: Precision,
) -> Result<HelloReply, DecodeError> {
    let refusal = Refusal::from_code(r.u8()).ok_or(DecodeError::Field("refusal"))?;
    Ok(HelloReply {
        precision,
        refusal,
        session: r.u32(),
        period_nanos: r.i64(),
        plan_hash: r.u64(),
        parameter_hash: r.u64(),
    })
}

pub(super) fn read_sensor<T: WireReal>(
    r: &mut Reader<'_>,
) -> Result<SensorMessage<T>, DecodeError> {
    let session = r.u32();
    let counter = r.u32();
    let flags = r.u8();
    if flags & !(SENSOR_CONTACT | SENSOR_INTERRUPT | SENSOR_IMU | SENSOR_FIX) != 0 {
        return Err(DecodeError::Field("sensor flags"));
    }
    let time_nanos = r.i64();
    let impact_count = r.u32();
    let state = read_state(r);
    let imu = (flags & SENSOR_IMU != 0).then(|| ImuSample {
        gyro: r.real(),
        accel_x: r.real(),
        accel_z: r.real(),
    });
    let fix = (flags & SENSOR_FIX != 0).then(|| PositionFix {
        taken_nanos: r.i64(),
        x: r.real(),
        z: r.real(),
        theta: r.real(),
    });
    Ok(SensorMessage {
        session,
        counter,
        interrupt: flags & SENSOR_INTERRUPT != 0,
        frame: SensorFrame {
            time_nanos,
            state,
            contact: flags & SENSOR_CONTACT != 0,
            impact_count,
            imu,
            fix,
        },
    })
}

pub(super) fn read_actuator<T: WireReal>(
    r: &mut Reader<'_>,
) -> Result<ActuatorMessage<T>, DecodeError> {
    let session = r.u32();
    let counter = r.u32();
    let flags = r.u8();
    if flags & !(ACT_FULL | ACT_INTERRUPT | ACT_SAFE | ACT_REBOUND | ACT_ESTIMATE) != 0
        || (flags & ACT_ESTIMATE != 0 && flags & ACT_FULL == 0)
    {
        return Err(DecodeError::Field("actuator flags"));
    }
    let mode = match r.u8() {
        0 => Mode::FreeFlight,
        1 => Mode::Contact,
        _ => return Err(DecodeError::Field("mode")),
    };
    let phase = r.u8();
    let transitions = r.u8();
    if usize::from(transitions) > ENTERED_LEN {
        return Err(DecodeError::Field("transitions"));
    }
    let mut entered = [0; ENTERED_LEN];
    for slot in &mut entered {
        *slot = r.u8();
    }
    let bits = r.u16();
    let mut faults = FaultFlags::NONE;
    let mut known = 0_u16;
    for (i, kind) in FaultKind::ALL.iter().enumerate() {
        let bit = 1_u16
            .checked_shl(u32::try_from(i).unwrap_or(u32::MAX))
            .unwrap_or(0);
        known |= bit;
        if bits & bit != 0 {
            faults.insert(*kind);
        }
    }
    if bits & !known != 0 {
        return Err(DecodeError::Field("faults"));
    }
    let new_fault = match r.u8() {
        0 => None,
        code => Some(
            *FaultKind::ALL
                .get(usize::from(code) - 1)
                .ok_or(DecodeError::Field("new fault"))?,
        ),
    };
    let command = Input {
        thrust: r.real(),
        flap: r.real(),
    };
    let full = flags & ACT_FULL != 0;
    let mut telemetry = Telemetry {
        interrupt: flags & ACT_INTERRUPT != 0,
        safe_command: flags & ACT_SAFE != 0,
        rebound: flags & ACT_REBOUND != 0,
        mode,
        phase,
        transitions,
        entered,
        faults,
        new_fault,
        command,
        ..Telemetry::default()
    };
    if full {
        telemetry.time_nanos = r.i64();
        telemetry.ticks = r.u64();
        telemetry.phase_entered_nanos = r.i64();
        telemetry.impacts = r.u32();
        telemetry.law = TimeLawSample {
            value: r.real(),
            rate: r.real(),
            accel: r.real(),
            jerk: r.real(),
            snap: r.real(),
        };
        telemetry.reference = read_state(r);
        telemetry.contact_reference = read_contact(r);
        telemetry.reference_input = Input {
            thrust: r.real(),
            flap: r.real(),
        };
        telemetry.error = read_state(r);
        telemetry.contact_error = read_contact(r);
        telemetry.lateral_force = r.real();
    }
    let estimate = if flags & ACT_ESTIMATE != 0 {
        Some(read_estimate(r)?)
    } else {
        None
    };
    Ok(ActuatorMessage {
        session,
        counter,
        full,
        telemetry,
        estimate,
    })
}

fn read_estimate<T: WireReal>(r: &mut Reader<'_>) -> Result<EstimateReport<T>, DecodeError> {
    let status = match r.u8() {
        0 => EstimateStatus::Initialising,
        1 => EstimateStatus::Valid,
        2 => EstimateStatus::Diverged,
        _ => return Err(DecodeError::Field("estimate status")),
    };
    let rejected = match r.u8() {
        0 => false,
        1 => true,
        _ => return Err(DecodeError::Field("estimate rejected")),
    };
    let (fused, rejections, skipped) = (r.u32(), r.u32(), r.u32());
    let state = read_state(r);
    let wall = r.real();
    let mut reals = |out: &mut [T]| {
        for slot in out {
            *slot = r.real();
        }
    };
    let mut estimator = EstimatorTelemetry {
        rejected,
        fused,
        rejections,
        skipped,
        ..EstimatorTelemetry::default()
    };
    reals(&mut estimator.biases);
    reals(&mut estimator.variances);
    reals(&mut estimator.innovations);
    Ok(EstimateReport {
        state,
        status,
        wall,
        estimator,
    })
}

pub(super) fn check_crc(bytes: &[u8]) -> Result<(), DecodeError> {
    let split = bytes.len().saturating_sub(CRC_LEN);
    let (body, tail) = bytes
        .split_at_checked(split)
        .ok_or(DecodeError::Truncated {
            length: bytes.len(),
            expected: HEADER_LEN + CRC_LEN,
        })?;
    let received = <[u8; CRC_LEN]>::try_from(tail)
        .map(u32::from_le_bytes)
        .map_err(|_| DecodeError::Truncated {
            length: bytes.len(),
            expected: HEADER_LEN + CRC_LEN,
        })?;
    let computed = CRC.checksum(body);
    if received == computed {
        Ok(())
    } else {
        Err(DecodeError::Crc { received, computed })
    }
}

pub(super) fn read_upload(r: &mut Reader<'_>) -> UploadMessage {
    let session = r.u32();
    let index = r.u8();
    let count = r.u8();
    let len = r.u8();
    let mut body = [0_u8; RECORD_MAX];
    for b in body.iter_mut().take(usize::from(len)) {
        *b = r.u8();
    }
    UploadMessage {
        session,
        index,
        count,
        len,
        body,
    }
}

pub(super) fn read_upload_ack(r: &mut Reader<'_>) -> Result<UploadAck, DecodeError> {
    let session = r.u32();
    let index = r.u8();
    let status = UploadStatus::from_code(r.u8()).ok_or(DecodeError::Field("upload status"))?;
    let len = usize::from(r.u8());
    let plan_hash = r.u64();
    let parameter_hash = r.u64();
    let mut text = [0_u8; crate::upload::TEXT_MAX];
    let bytes = text
        .get_mut(..len)
        .ok_or(DecodeError::Field("upload text"))?;
    for b in bytes.iter_mut() {
        *b = r.u8();
    }
    Ok(UploadAck {
        session,
        index,
        status,
        plan_hash,
        parameter_hash,
        text: Text::from_bytes(bytes),
    })
}

/// A text of `len` bytes (at most [`crate::upload::TEXT_MAX`]).
fn read_text(r: &mut Reader<'_>, len: usize) -> Result<Text, DecodeError> {
    let mut text = [0_u8; crate::upload::TEXT_MAX];
    let bytes = text
        .get_mut(..len)
        .ok_or(DecodeError::Field("text length"))?;
    for b in bytes.iter_mut() {
        *b = r.u8();
    }
    Ok(Text::from_bytes(bytes))
}

pub(super) fn read_param<T: WireReal>(r: &mut Reader<'_>) -> Result<ParamRequest<T>, DecodeError> {
    let session = r.u32();
    let op = match r.u8() {
        0 => ParamOp::Get,
        1 => ParamOp::Find,
        2 => ParamOp::Set,
        _ => return Err(DecodeError::Field("parameter op")),
    };
    let index = r.u8();
    let len = usize::from(r.u8());
    let value = r.real();
    Ok(ParamRequest {
        session,
        op,
        index,
        value,
        name: read_text(r, len)?,
    })
}

pub(super) fn read_param_reply<T: WireReal>(
    r: &mut Reader<'_>,
) -> Result<ParamReply<T>, DecodeError> {
    let session = r.u32();
    let status = ParamStatus::from_code(r.u8()).ok_or(DecodeError::Field("parameter status"))?;
    let index = r.u8();
    let len = usize::from(r.u8());
    let count = r.u8();
    let parameter_hash = r.u64();
    let value = r.real();
    Ok(ParamReply {
        session,
        status,
        index,
        count,
        value,
        parameter_hash,
        text: read_text(r, len)?,
    })
}
