//! Links the model, the controller and the link into a freestanding library. See `Cargo.toml`.
#![no_std]

// Link every crate even where no item of theirs is used yet.
extern crate dfmav_control;
extern crate dfmav_link;
extern crate dfmav_model;

use core::panic::PanicInfo;

use dfmav_model::{Params, TimeLawSample, free_flight_reference};

#[panic_handler]
fn panic(_info: &PanicInfo<'_>) -> ! {
    loop {}
}

/// Forces code generation of the f32 model path, as firmware would use it.
#[unsafe(no_mangle)]
pub extern "C" fn dfmav_hover_thrust_f32(height: f32) -> f32 {
    let params = Params::<f32>::paper();
    free_flight_reference(
        &params,
        &TimeLawSample::constant(0.0),
        &TimeLawSample::constant(height),
    )
    .map_or(0.0, |reference| reference.input.thrust)
}

/// A transport with nothing to read, for the link's serving loop below.
struct Silent;

impl dfmav_link::ByteIo for Silent {
    type Error = ();
    fn read_byte(&mut self) -> Result<Option<u8>, ()> {
        Ok(None)
    }
    fn write_bytes(&mut self, _bytes: &[u8]) -> Result<(), ()> {
        Ok(())
    }
}

/// Forces code generation of the firmware's f32 serving loop (decode, tick, encode).
#[unsafe(no_mangle)]
pub extern "C" fn dfmav_link_poll_f32() -> bool {
    let config = dfmav_control::Config::standard(dfmav_control::PAPER_PLAN_F32, 1_000_000);
    match dfmav_link::Server::new(&config) {
        Ok(mut server) => server.poll(&mut Silent).is_ok(),
        Err(_) => false,
    }
}
