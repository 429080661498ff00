//! The board support for an STM32F405 (QEMU's `netduinoplus2`), on the vendor's peripheral
//! access crate (`stm32f4`, generated from ST's SVD): USART1 on PA9 (TX) and PA10 (RX), and
//! the core's SysTick ([`crate::systick`]).
//!
//! The set-up is what a board needs: the GPIOA and USART1 clocks on (RCC), PA9 and PA10 in
//! their alternate function 7, the baud rate, the transmitter and receiver on. It does not
//! touch the system clock: the chip runs on its 16 MHz HSI from reset, and a clock tree set-up
//! waits for `RCC_CR.HSERDY`/`PLLRDY`, which QEMU 7.2 never sets (its STM32F405 has no RCC
//! model: the RCC and GPIO blocks are unimplemented devices that ignore writes and read 0, so
//! such a wait never ends). The writes below are harmless there and right on a board.

use stm32f4::stm32f405 as pac;

use crate::board::ByteLink;

/// The processor clock SysTick counts, Hz: QEMU's `netduinoplus2` clocks the core at 168 MHz
/// whatever the RCC says (on a board at reset it is the 16 MHz HSI; a port that sets up the
/// PLL sets this to its result).
pub const SYSTEM_CLOCK_HZ: u32 = 168_000_000;

/// USART1's kernel clock (APB2) at reset, Hz: the HSI, undivided.
const PCLK2_HZ: u32 = 16_000_000;

/// The core's SysTick at [`SYSTEM_CLOCK_HZ`].
pub type SysTick = crate::systick::SysTick<SYSTEM_CLOCK_HZ>;

/// The link's serial port.
pub type Uart = Usart1;

/// The board's name, for messages.
pub const BOARD: &str = "netduinoplus2 (STM32F405)";

/// USART1, polled (no interrupts).
pub struct Usart1 {
    usart: pac::USART1,
}

impl Usart1 {
    /// Clocks and routes USART1 and enables it at `baud`, 8N1.
    ///
    /// # Safety
    /// At most one `Usart1` may exist, and nothing else may use RCC, GPIOA or USART1.
    pub unsafe fn new(baud: u32) -> Self {
        // SAFETY: the caller owns these peripherals.
        let p = unsafe { pac::Peripherals::steal() };
        p.RCC.ahb1enr().modify(|_, w| w.gpioaen().set_bit());
        p.RCC.apb2enr().modify(|_, w| w.usart1en().set_bit());
        p.GPIOA
            .moder()
            .modify(|_, w| w.moder9().alternate().moder10().alternate());
        p.GPIOA.afrh().modify(|_, w| w.afrh9().af7().afrh10().af7());
        let divider = u16::try_from((PCLK2_HZ / baud.max(1)).max(16)).unwrap_or(u16::MAX);
        // SAFETY: any 16-bit value is a valid BRR (mantissa and fraction).
        p.USART1.brr().write(|w| unsafe { w.bits(divider) });
        p.USART1
            .cr1()
            .write(|w| w.ue().set_bit().te().set_bit().re().set_bit());
        Self { usart: p.USART1 }
    }
}

impl ByteLink for Usart1 {
    fn write_byte(&mut self, byte: u8) {
        while self.usart.sr().read().txe().bit_is_clear() {}
        self.usart.dr().write(|w| w.dr().set(u16::from(byte)));
    }

    fn read_byte(&mut self) -> Option<u8> {
        // Reading SR then DR also clears an overrun (SR.ORE).
        if self.usart.sr().read().rxne().bit_is_clear() {
            return None;
        }
        Some((self.usart.dr().read().dr().bits() & 0xFF) as u8)
    }
}
