"""truckbus: the CAN contract shared by plant and ECU.

The frame layouts live only in ``dbc/truck.dbc``; this package loads it, protects
and checks periodic frames end to end (alive counter and CRC-8), and computes the
schedule's bus load. It knows nothing of the plant's models or the ECU's diagnosis.
"""
