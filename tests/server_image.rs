//! The server in front of the real register image (registers::SharedImage,
//! default configuration): the docs/PLC.md register promises over Modbus/TCP.

mod server_support;

use std::collections::HashMap;
use std::sync::Arc;

use crane_core::config::load_with_env;
use crane_core::registers::{RegisterMap, SharedImage, Value};
use server_support::{connect_from, spawn_server};
use tokio_modbus::client::tcp::attach_slave;
use tokio_modbus::prelude::*;

/// The server on the default image, and a client context from loopback source
/// `src` for unit `unit`; the sender stops the server.
async fn start(
    src: [u8; 4],
    unit: Slave,
) -> (
    Arc<SharedImage>,
    client::Context,
    tokio::sync::oneshot::Sender<()>,
) {
    let config = load_with_env(None, HashMap::new()).expect("embedded default is valid");
    let image = SharedImage::new(RegisterMap::from_config(&config));
    let mut cfg = config.server.clone();
    cfg.listen = "127.0.0.1:0".parse().unwrap();
    cfg.writers = vec!["127.0.0.1/32".parse().unwrap()];
    let (addr, _stats, stop, _task) = spawn_server(cfg, image.clone()).await;
    let ctx = attach_slave(connect_from(src, addr).await, unit);
    (image, ctx, stop)
}

fn addr_of(image: &SharedImage, name: &str) -> u16 {
    image.map().field(name).expect(name).address
}

#[tokio::test]
async fn plc_writes_reach_the_image_and_controller_registers_are_read_only() {
    let (image, mut ctx, stop) = start([127, 0, 0, 1], Slave(255)).await;

    let hb = addr_of(&image, "plc.heartbeat");
    ctx.write_single_register(hb, 4242).await.unwrap().unwrap();
    assert_eq!(image.field_value("plc.heartbeat"), Some(Value::U16(4242)));
    assert_eq!(
        ctx.read_holding_registers(hb, 1).await.unwrap(),
        Ok(vec![4242])
    );

    // an f32 target, high word first, written whole with FC16
    let target = addr_of(&image, "trolley.target");
    let bits = 12.5f32.to_bits();
    let words = [(bits >> 16) as u16, bits as u16];
    ctx.write_multiple_registers(target, &words)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(image.field_value("trolley.target"), Some(Value::F32(12.5)));
    assert_eq!(
        ctx.read_input_registers(target, 2).await.unwrap(),
        Ok(words.to_vec())
    );
    // half a REAL is refused
    assert_eq!(
        ctx.write_single_register(target, 0).await.unwrap(),
        Err(ExceptionCode::IllegalDataAddress)
    );

    // FC23 writes the heartbeat and reads it back in one operation
    assert_eq!(
        ctx.read_write_multiple_registers(hb, 1, hb, &[7])
            .await
            .unwrap(),
        Ok(vec![7])
    );

    let ctl = addr_of(&image, "controller.heartbeat");
    assert_eq!(
        ctx.write_single_register(ctl, 1).await.unwrap(),
        Err(ExceptionCode::IllegalDataAddress)
    );
    assert_eq!(
        image.field_value("controller.heartbeat"),
        Some(Value::U16(0))
    );
    assert_eq!(
        ctx.read_holding_registers(u16::MAX, 1).await.unwrap(),
        Err(ExceptionCode::IllegalDataAddress)
    );
    assert_eq!(
        ctx.read_holding_registers(hb, 126).await.unwrap(),
        Err(ExceptionCode::IllegalDataValue)
    );
    let _ = stop.send(());
}

#[tokio::test]
async fn a_client_outside_writers_cannot_change_the_image() {
    let (image, mut ctx, stop) = start([127, 0, 0, 2], Slave(1)).await;
    let hb = addr_of(&image, "plc.heartbeat");
    assert_eq!(
        ctx.write_single_register(hb, 99).await.unwrap(),
        Err(ExceptionCode::IllegalFunction)
    );
    assert_eq!(
        ctx.write_multiple_registers(hb, &[99]).await.unwrap(),
        Err(ExceptionCode::IllegalFunction)
    );
    assert_eq!(image.field_value("plc.heartbeat"), Some(Value::U16(0)));
    assert_eq!(
        ctx.read_holding_registers(hb, 1).await.unwrap(),
        Ok(vec![0])
    );
    let _ = stop.send(());
}
