//! The server in front of the real register image (registers::SharedImage,
//! default configuration): the docs/PLC.md register promises over Modbus/TCP.

use std::collections::HashMap;
use std::sync::Arc;

use crane_core::config::load_with_env;
use crane_core::registers::{RegisterMap, SharedImage, Value};
use crane_testkit::server::{connect_from, spawn_server};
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
    cfg.listen = Some("127.0.0.1:0".parse().unwrap());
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

/// When each axis's `<axis>.position` value arrived, as the control cycle gets it.
fn arrivals(image: &SharedImage) -> Vec<Option<std::time::Instant>> {
    let (mut packed, mut inputs, mut arrived) = (Vec::new(), Default::default(), Vec::new());
    image.snapshot_inputs_stamped_into(&mut packed, &mut inputs, &mut arrived);
    arrived
}

fn real(v: f32) -> [u16; 2] {
    let bits = v.to_bits();
    [(bits >> 16) as u16, bits as u16]
}

#[tokio::test]
async fn a_position_written_over_tcp_is_stamped_with_its_arrival() {
    use std::time::Instant;
    let (image, mut ctx, stop) = start([127, 0, 0, 1], Slave(255)).await;
    let pos = addr_of(&image, "trolley.position");
    let t = image
        .map()
        .axes()
        .iter()
        .position(|a| a == "trolley")
        .unwrap();
    assert!(arrivals(&image).iter().all(Option::is_none));

    let before = Instant::now();
    ctx.write_multiple_registers(pos, &real(3.25))
        .await
        .unwrap()
        .unwrap();
    let after = Instant::now();
    let first = arrivals(&image)[t].expect("FC16 stamps the position");
    assert!(before <= first && first <= after);

    // A read, a write of the target only and a refused write leave the stamp.
    ctx.read_holding_registers(pos, 2).await.unwrap().unwrap();
    ctx.write_multiple_registers(addr_of(&image, "trolley.target"), &real(8.0))
        .await
        .unwrap()
        .unwrap();
    assert_eq!(
        ctx.write_single_register(pos, 0).await.unwrap(),
        Err(ExceptionCode::IllegalDataAddress)
    );
    assert_eq!(arrivals(&image)[t], Some(first));

    // FC23 stamps as FC16 does.
    let before = Instant::now();
    ctx.read_write_multiple_registers(pos, 2, pos, &real(3.5))
        .await
        .unwrap()
        .unwrap();
    let second = arrivals(&image)[t].expect("FC23 stamps the position");
    assert!(second >= before && second > first);
    let _ = stop.send(());

    // A client outside `writers` stamps nothing.
    let (image, mut ctx, stop) = start([127, 0, 0, 2], Slave(1)).await;
    let pos = addr_of(&image, "trolley.position");
    assert_eq!(
        ctx.write_multiple_registers(pos, &real(1.0)).await.unwrap(),
        Err(ExceptionCode::IllegalFunction)
    );
    assert!(arrivals(&image).iter().all(Option::is_none));
    let _ = stop.send(());
}
