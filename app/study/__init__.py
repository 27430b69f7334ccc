"""The study itself: the study file, its flow, the catalogue, seeding the stimulus set, exports."""
