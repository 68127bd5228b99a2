// hierplan's Slice definition of the Qwerk motor service (ZeroC Ice, encoding 1.0, protocol 1.0).
//
// What is known from public TeRK client code (facts, not copied code):
//   * the motor service is the Ice object with identity "::TeRK::MotorController", reached at
//     "tcp -h <qwerk address> -p 10101", usually with a 2.5 s client timeout;
//   * MotorController::execute(MotorCommand) takes a struct of five sequences, one element per
//     motor port (the Qwerk has four): motorMask, motorModes, motorPositions, motorVelocities
//     (encoder ticks/s) and motorAccelerations (ticks/s^2, 16000 a common default);
//   * MotorMode has at least MotorSpeedControl, a position mode and MotorOff;
//   * the firmware of that era spoke Ice protocol 1.0 with encoding 1.0.
//
// RECONSTRUCTED by hierplan (the full Slice file was never published with those clients), to be
// checked against a real Qwerk before relying on it:
//   * the sequence type names (BooleanArray, MotorModeArray, IntArray) -- names do not reach the
//     wire, only the element types and their order do;
//   * the element types: bool for the mask, 32-bit int for positions, velocities and
//     accelerations;
//   * the enumerator order MotorSpeedControl = 0, MotorPositionControl = 1, MotorOff = 2 (the
//     wire carries the ordinal, so a different order on the robot means different modes);
//   * the field order inside MotorCommand (struct members are marshalled in declaration order);
//   * execute returns nothing and raises no user exception;
//   * the object identity is the interface's type id, "::TeRK::MotorController" (name), with an
//     empty category. hierplan keeps it a parameter (`identity`) of the bridge and emulator.
// Everything hardware may need changed at run time (ports, ticks per revolution, directions,
// acceleration, endpoint, timeout) is a parameter of the nodes, not part of this file.

#pragma once

module TeRK
{
    enum MotorMode { MotorSpeedControl, MotorPositionControl, MotorOff };

    sequence<bool> BooleanArray;
    sequence<MotorMode> MotorModeArray;
    sequence<int> IntArray;

    struct MotorCommand
    {
        BooleanArray motorMask;          // true: this port takes the command below
        MotorModeArray motorModes;       // per port
        IntArray motorPositions;         // encoder ticks (MotorPositionControl)
        IntArray motorVelocities;        // encoder ticks per second
        IntArray motorAccelerations;     // encoder ticks per second squared
    };

    interface MotorController
    {
        void execute(MotorCommand command);
    };
};
