//! The server over loopback with tokio-modbus's own client: every served
//! function code round-trips, and each exception the contract names arrives.

use crane_testkit::server::{config, TestServer, CONTROLLER_FROM};
use tokio_modbus::client::tcp::connect_slave;
use tokio_modbus::prelude::*;

#[tokio::test]
async fn fc3_fc4_fc6_fc16_fc23_round_trip() {
    let (srv, mut ctx) = TestServer::with_modbus_client(config(), Slave(255)).await;

    assert_eq!(
        ctx.read_holding_registers(3, 4).await.unwrap(),
        Ok(vec![3, 4, 5, 6])
    );
    assert_eq!(
        ctx.read_input_registers(98, 2).await.unwrap(),
        Ok(vec![98, 99])
    );
    // the protocol maximum of 125 registers is allowed
    let all = ctx.read_holding_registers(0, 100).await.unwrap().unwrap();
    assert_eq!(all.len(), 100);

    ctx.write_single_register(10, 0xBEEF)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(srv.bank.get(10), 0xBEEF);

    ctx.write_multiple_registers(20, &[1, 2, 3])
        .await
        .unwrap()
        .unwrap();
    assert_eq!(
        ctx.read_holding_registers(20, 3).await.unwrap(),
        Ok(vec![1, 2, 3])
    );
    // FC4 reads the same table
    assert_eq!(
        ctx.read_input_registers(20, 3).await.unwrap(),
        Ok(vec![1, 2, 3])
    );

    let rw = ctx
        .read_write_multiple_registers(29, 3, 30, &[7, 8])
        .await
        .unwrap();
    assert_eq!(rw, Ok(vec![29, 7, 8]), "FC23 reads after writing");

    let snap = srv.stats.snapshot();
    assert_eq!(snap.requests_answered, 8);
    assert_eq!(snap.exceptions_sent, 0);
    assert_eq!(snap.connections, 1);
    srv.shutdown().await.unwrap();
}

#[tokio::test]
async fn exceptions_01_02_03() {
    let (srv, mut ctx) = TestServer::with_modbus_client(config(), Slave(1)).await;

    // 01: coils are not served, nor FC22
    assert_eq!(
        ctx.read_coils(0, 8).await.unwrap(),
        Err(ExceptionCode::IllegalFunction)
    );
    assert_eq!(
        ctx.write_single_coil(0, true).await.unwrap(),
        Err(ExceptionCode::IllegalFunction)
    );
    assert_eq!(
        ctx.masked_write_register(0, 0xFF, 0).await.unwrap(),
        Err(ExceptionCode::IllegalFunction)
    );
    // 02: outside the map, and a write to a controller register (nothing changes)
    assert_eq!(
        ctx.read_holding_registers(99, 2).await.unwrap(),
        Err(ExceptionCode::IllegalDataAddress)
    );
    assert_eq!(
        ctx.write_multiple_registers(CONTROLLER_FROM - 1, &[0, 0])
            .await
            .unwrap(),
        Err(ExceptionCode::IllegalDataAddress)
    );
    assert_eq!(srv.bank.get(CONTROLLER_FROM - 1), CONTROLLER_FROM - 1);
    // 03: over the protocol's quantity limit
    assert_eq!(
        ctx.read_holding_registers(0, 126).await.unwrap(),
        Err(ExceptionCode::IllegalDataValue)
    );
    // (the client itself refuses to encode FC16 over 123 words; see server_defects.rs)
    assert_eq!(
        ctx.read_input_registers(0, 0).await.unwrap(),
        Err(ExceptionCode::IllegalDataValue)
    );
    // the connection survived every exception
    assert_eq!(ctx.read_holding_registers(5, 1).await.unwrap(), Ok(vec![5]));

    let snap = srv.stats.snapshot();
    assert_eq!(snap.exceptions_sent, 7);
    assert_eq!(snap.requests_answered, 8);
    srv.shutdown().await.unwrap();
}

#[tokio::test]
async fn unit_ids_0_1_255_served_others_answer_gateway_exception() {
    let srv = TestServer::start(config()).await;
    for unit in [0u8, 1, 255] {
        let mut ctx = connect_slave(srv.addr, Slave(unit)).await.unwrap();
        assert_eq!(
            ctx.read_holding_registers(7, 1).await.unwrap(),
            Ok(vec![7]),
            "unit {unit}"
        );
    }
    for unit in [2u8, 17, 254] {
        let mut ctx = connect_slave(srv.addr, Slave(unit)).await.unwrap();
        assert_eq!(
            ctx.read_holding_registers(7, 1).await.unwrap(),
            Err(ExceptionCode::GatewayTargetDevice),
            "unit {unit}"
        );
        assert_eq!(
            ctx.write_single_register(7, 0).await.unwrap(),
            Err(ExceptionCode::GatewayTargetDevice)
        );
    }
    assert_eq!(srv.bank.get(7), 7, "no write through an unserved unit id");
    srv.shutdown().await.unwrap();
}

#[tokio::test]
async fn shutdown_closes_open_connections_and_returns_ok() {
    let (srv, mut ctx) = TestServer::with_modbus_client(config(), Slave(1)).await;
    assert!(ctx.read_holding_registers(0, 1).await.unwrap().is_ok());
    let stats = std::sync::Arc::clone(&srv.stats);
    srv.shutdown().await.unwrap();
    assert_eq!(stats.snapshot().connections, 0);
    assert!(ctx.read_holding_registers(0, 1).await.is_err());
}
