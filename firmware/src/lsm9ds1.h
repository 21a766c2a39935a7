/* LSM9DS1 registers (ST datasheet DocID025715 Rev 3, §6–§8) and the configuration of the
 * thesis (§3.1): accelerometer + gyroscope at 238 Hz, ±8 g, ±500 dps, digital low-pass at
 * 26.4 Hz (accelerometer, ODR/9) and 29 Hz (gyroscope, BW_G = 01), data-ready on INT1
 * (accelerometer) and INT2 (gyroscope), active low. */
#ifndef GAIT_FW_LSM9DS1_H
#define GAIT_FW_LSM9DS1_H

#include <stdint.h>

/* 7-bit I2C addresses with SDO_AG and SDO_M high (SparkFun breakout, thesis fig. 3.7). */
#define LSM9DS1_AG_ADDR 0x6B
#define LSM9DS1_M_ADDR 0x1E

/* Accelerometer and gyroscope */
#define INT1_CTRL 0x0C
#define INT2_CTRL 0x0D
#define WHO_AM_I 0x0F
#define CTRL_REG1_G 0x10
#define CTRL_REG2_G 0x11
#define CTRL_REG3_G 0x12
#define OUT_TEMP_L 0x15
#define STATUS_REG 0x17
#define STATUS_XLDA 0x01
#define STATUS_GDA 0x02
#define OUT_X_L_G 0x18
#define CTRL_REG4 0x1E
#define CTRL_REG5_XL 0x1F
#define CTRL_REG6_XL 0x20
#define CTRL_REG7_XL 0x21
#define CTRL_REG8 0x22
#define CTRL_REG9 0x23
#define OUT_X_L_XL 0x28

#define WHO_AM_I_AG_VALUE 0x68

/* Magnetometer */
#define WHO_AM_I_M 0x0F
#define CTRL_REG1_M 0x20
#define CTRL_REG2_M 0x21
#define CTRL_REG3_M 0x22
#define CTRL_REG4_M 0x23
#define CTRL_REG5_M 0x24
#define STATUS_REG_M 0x27
#define OUT_X_L_M 0x28
#define WHO_AM_I_M_VALUE 0x3D
/* The magnetometer increments the sub-address only when its bit 7 is set. */
#define M_AUTO_INCREMENT 0x80

/* Configuration values */
/* ODR_G = 100 (238 Hz), FS_G = 01 (500 dps), BW_G = 01 (29 Hz at 238 Hz) */
#define CFG_CTRL_REG1_G 0x89
/* OUT_SEL = 10: output after LPF2, so BW_G applies */
#define CFG_CTRL_REG2_G 0x02
/* ODR_XL = 100 (238 Hz), FS_XL = 11 (±8 g), BW_SCAL_ODR = 0 (anti-aliasing by ODR) */
#define CFG_CTRL_REG6_XL 0x98
/* HR = 1, DCF = 10: digital low-pass at ODR/9 = 26.4 Hz */
#define CFG_CTRL_REG7_XL 0xC0
/* BDU = 1, H_LACTIVE = 1 (interrupts active low), push-pull, IF_ADD_INC = 1 */
#define CFG_CTRL_REG8 0x64
#define CTRL_REG8_SW_RESET 0x05
#define CFG_INT1_CTRL 0x01 /* INT1_DRDY_XL */
#define CFG_INT2_CTRL 0x02 /* INT2_DRDY_G */

/* TEMP_COMP = 1, OM = 11 (ultra-high performance X/Y), DO = 111 (80 Hz) */
#define CFG_CTRL_REG1_M 0xFC
#define CFG_CTRL_REG2_M 0x00 /* ±4 gauss */
#define CFG_CTRL_REG3_M 0x00 /* continuous conversion, I2C on */
#define CFG_CTRL_REG4_M 0x0C /* OMZ = 11 (ultra-high performance Z) */
#define CFG_CTRL_REG5_M 0x40 /* BDU */
#define STATUS_M_ZYXDA 0x08

/* What the DEVICE_INFO frame reports; it must agree with the CFG_ values above. */
#define CFG_ACC_RANGE_G 8
#define CFG_GYR_RANGE_DPS 500
#define CFG_MAG_RANGE_GAUSS 4
#define CFG_ODR_DECIHZ 2380
#define CFG_MAG_ODR_DECIHZ 800

#endif
